# The two commands of the README. Both install what they need first (tested versions in constraints.txt).
PIP_INSTALL = python -m pip install -q -c constraints.txt

.PHONY: main test lint benchmarks

# Set up and run the main job: a short training on Ant-v4 (zoo_hyperparams/binned_dqn.yml) that saves a model,
# checkpoints, evaluations and TensorBoard logs in logs/binned_dqn/Ant-v4_<n>/ (python -m sb3_lex is sb3-lex)
main:
	$(PIP_INSTALL) -e .
	python -m sb3_lex train --algo binned_dqn --env Ant-v4 -n 20000 -f logs --eval-freq 5000 --save-freq 5000 --seed 0

# Set up and run the test suite (and the linter)
test:
	$(PIP_INSTALL) -e ".[tests]"
	ruff check .
	python -m pytest -q --durations=10

benchmarks:
	$(PIP_INSTALL) -e .
	python benchmarks/throughput.py
