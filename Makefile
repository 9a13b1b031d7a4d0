# The two commands of the README. Both install what they need first (tested versions in constraints.txt).
PIP_INSTALL = python -m pip install -q -c constraints.txt

.PHONY: main main-benchmark test lint benchmarks

# Set up and run the main job: a short training on Ant-v4 (zoo_hyperparams/binned_dqn.yml) that saves a model,
# checkpoints, evaluations and TensorBoard logs in logs/binned_dqn/Ant-v4_<n>/ (python -m sb3_lex is sb3-lex)
main:
	$(PIP_INSTALL) -e .
	python -m sb3_lex train --algo binned_dqn --env Ant-v4 -n 20000 -f logs --eval-freq 5000 --save-freq 5000 --seed 0

# The main job as a benchmark (for `make main` once the Ant recipe is final): BinnedDQN on 5FWD+HLT+CST against LexDQN
# on [5FWD,HLT,CST] and [HLT,5FWD,CST] on Ant-v4, 2 seeds, 300k steps, 2 runs at a time (~30 min on 2 cores), then
# the report in runs/main/report/ (sb3_lex/benchmark/grids/main.yml). Run it again to resume after a stop.
main-benchmark:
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
