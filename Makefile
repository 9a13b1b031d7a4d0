# The two commands of the README. Both install what they need first (tested versions in constraints.txt).
PIP_INSTALL = python -m pip install -q -c constraints.txt

.PHONY: main test check-install benchmarks docs

# Set up and run the main job: a small reproduction of the study (sb3_lex/benchmark/grids/study.yml, "main" names
# it): BinnedDQN on 5FWD+HLT+CST against LexDQN on [5FWD,HLT,CST] and [HLT,5FWD,CST], each with its configuration
# of the study's protocol, on Ant-v4, 2 seeds, 300k steps each, 2 runs at a time (54 min on 2 idle cores), each
# followed by its test phase, then the report with its plots in runs/main/report/. Run it again to resume after a stop.
main:
	$(PIP_INSTALL) -e .
	python -m sb3_lex benchmark main --seeds 0-1 --workers 2 --train-args "--eval-freq 50000" -o runs/main

# Set up and run the test suite (and the linter): one pytest-xdist worker per core (at most 4), each test module in
# one worker (its module fixtures are built once)
test:
	$(PIP_INSTALL) -e ".[tests]"
	ruff check .
	python -m pytest -q --numprocesses=auto --maxprocesses=4 --dist loadscope --durations=10

# The main job's install path as a new user meets it: a fresh virtual environment with the main job's install
# alone (no extras), the CLI, the package's imports, and the smoke grid through sb3-lex benchmark with its report
# (a few minutes; pip's cache is reused). CI runs it after the tests.
CHECK_VENV ?= $(or $(TMPDIR),/tmp)/sb3_lex_check_install
check-install:
	rm -rf $(CHECK_VENV)
	python -m venv $(CHECK_VENV)
	$(CHECK_VENV)/bin/python -m pip install -q -c constraints.txt -e .
	$(CHECK_VENV)/bin/sb3-lex --help > /dev/null
	$(CHECK_VENV)/bin/python -c "import sb3_lex.analysis, sb3_lex.benchmark, sb3_lex.zoo"
	$(CHECK_VENV)/bin/sb3-lex benchmark smoke --seeds 0 -o $(CHECK_VENV)/runs/smoke
	test -f $(CHECK_VENV)/runs/smoke/report/report.html

benchmarks:
	$(PIP_INSTALL) -e .
	python benchmarks/throughput.py

# The documentation site (Sphinx, docs/): warnings are errors; open docs/_build/html/index.html
docs:
	$(PIP_INSTALL) -e ".[docs]"
	python -m sphinx -W --keep-going -b html docs docs/_build/html
