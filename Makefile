# The two commands of the README. Both install what they need first (tested versions in constraints.txt).
PIP_INSTALL = python -m pip install -q -c constraints.txt

.PHONY: main test lint benchmarks

# Set up and run the main job: a short real benchmark on Ant-v4 with the Ant recipe (zoo_hyperparams/, see
# benchmarks/RESULTS.md): BinnedDQN on 5FWD+HLT+CST against LexDQN on [5FWD,HLT,CST] and [HLT,5FWD,CST], 2 seeds,
# 300k steps each, 2 runs at a time (~30 min on 2 cores), each followed by its test phase, then the report with its
# plots in runs/main/report/ (sb3_lex/benchmark/grids/main.yml). Run it again to resume after a stop.
main:
	$(PIP_INSTALL) -e .
	python -m sb3_lex benchmark main --seeds 0-1 --workers 2 --train-args "--eval-freq 50000" -o runs/main

# Set up and run the test suite (and the linter)
test:
	$(PIP_INSTALL) -e ".[tests]"
	ruff check .
	python -m pytest -q --durations=10

benchmarks:
	$(PIP_INSTALL) -e .
	python benchmarks/throughput.py
