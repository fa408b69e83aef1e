# The two commands of the README. Both create .venv/ with the locked stack first if it is missing or stale.
PY := .venv/bin/python
TRAIN_FLAGS ?=
PYTEST_FLAGS ?=

.PHONY: setup train test bench clean

# ACCEL=cuda12 installs the CUDA 12 lock (requirements/lock-cuda12.txt) instead of the CPU one.
ACCEL ?= cpu

setup:
	@ACCEL=$(ACCEL) bash scripts/setup_env.sh

# Train DecQN on dmc:walker_walk with the paper's state hyperparameters (1M actor steps, single process).
train: setup
	$(PY) -m launch.train --env=dmc:walker_walk --num_steps=1000000 --workdir=runs/walker_walk $(TRAIN_FLAGS)

test: setup
	$(PY) -m pytest -q tests $(PYTEST_FLAGS)

bench: setup
	$(PY) -m benchmarks.bench --out=bench.json

clean:
	rm -rf .venv
