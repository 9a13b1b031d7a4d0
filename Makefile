# The two commands of the README. Both install what they need first (tested versions in constraints.txt).
PIP_INSTALL = python -m pip install -q -c constraints.txt

.PHONY: main test lint benchmarks

# Set up and run the main job: a short training on Ant-v4 that saves a model and TensorBoard logs
main:
	$(PIP_INSTALL) -e .
	python -m sb3_lex.demo --timesteps 20000 --log-folder logs

# Set up and run the test suite (and the linter)
test:
	$(PIP_INSTALL) -e ".[tests]"
	ruff check .
	python -m pytest -q --durations=10

benchmarks:
	$(PIP_INSTALL) -e .
	python benchmarks/throughput.py
