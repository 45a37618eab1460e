# ccdmpc - one local virtual environment, made from pyproject.toml when it changes.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: run validation test test-all bench tables lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

# The main job: the Section V.B validation of the base design over the full UDDS
# (writes results/validation/ and results/validation.md).
run: $(STAMP)
	$(PY) -m ccdmpc.cli run-main

validation: run

test: $(STAMP)
	$(PY) -m pytest

test-all: $(STAMP)
	$(PY) -m pytest -m ""

# Full benchmark: whole-UDDS evaluations for each phi_1, 3 repeats (about an hour here).
# A quick look: make bench BENCH_ARGS="--until 60 --repeats 1 --parallel-evals 4"
BENCH_ARGS ?=
bench: $(STAMP)
	$(PY) benchmarks/run_benchmarks.py --out results/benchmarks.md $(BENCH_ARGS)

tables: $(STAMP)
	$(PY) -m ccdmpc.cli tables --so-far plant_only

lint: $(STAMP)
	$(PY) -m ruff check ccdmpc problems tests benchmarks

clean:
	rm -rf $(VENV) .pytest_cache
