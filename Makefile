# revolt: the two set-up commands are `make run` (a small evolution plus its figures)
# and `make test`. Both install what they need first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
# Two installs: the runtime (what `make run` needs) and everything (tests, lint, bench:
# every optional feature, since the suite tests them all).
RUN_STAMP := $(VENV)/.installed-run
STAMP := $(VENV)/.installed
TEST_EXTRAS := dev,ray,parquet,postgres,mujoco
# The documentation site needs the docs extra beside everything the API pages import.
DOCS_STAMP := $(VENV)/.installed-docs
# Exact versions of every dependency: bit-identical replays and the golden file depend on them.
# Pins of packages an install does not ask for (an extra left out) install nothing.
LOCK := constraints.txt
DB ?= results.db
OUT ?= figures

.PHONY: install install-run test lint docs run bench clean lock

$(VENV)/bin/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip >/dev/null

$(RUN_STAMP): pyproject.toml $(LOCK) | $(VENV)/bin/python
	$(BIN)/pip install -q -c $(LOCK) -e .
	touch $(RUN_STAMP)

$(STAMP): pyproject.toml $(LOCK) | $(VENV)/bin/python
	$(BIN)/pip install -q -c $(LOCK) -e '.[$(TEST_EXTRAS)]'
	touch $(STAMP) $(RUN_STAMP)

# Refresh the lock: the newest versions pyproject.toml allows, installed into a scratch
# environment and written to $(LOCK). Re-record the golden file after it
# (docs/howto/regression.md).
lock:
	rm -rf .venv-lock
	$(PY) -m venv .venv-lock
	.venv-lock/bin/pip install --upgrade pip >/dev/null
	.venv-lock/bin/pip install -q -e '.[$(TEST_EXTRAS),docs]'
	{ sed -n '1,2p' $(LOCK); .venv-lock/bin/pip freeze --exclude-editable | grep -v '^-e'; } > $(LOCK).new
	mv $(LOCK).new $(LOCK)
	rm -rf .venv-lock

$(DOCS_STAMP): $(STAMP)
	$(BIN)/pip install -q -c $(LOCK) -e '.[$(TEST_EXTRAS),docs]'
	touch $(DOCS_STAMP)

install: $(STAMP)

install-run: $(RUN_STAMP)

# Two processes (pytest-xdist), a test module to each at a time: the shared fixtures
# (the tiny evolution, the Ray cluster) are made once per process.
test: $(STAMP)
	$(BIN)/pytest -q -n 2 --dist loadfile

lint: $(DOCS_STAMP)
	$(BIN)/ruff check revolt tests scripts studies docs
	$(BIN)/ruff format --check revolt tests scripts studies docs
	$(BIN)/mypy

# The site, from scratch (-E), every warning an error (-W), into docs/_build/html; its
# source is the repository (docs/conf.py says which parts).
docs: $(DOCS_STAMP)
	$(BIN)/sphinx-build -E -W --keep-going -q -b html -c docs . docs/_build/html

run: $(RUN_STAMP)
	$(BIN)/revolt evolve --config experiments.toml --profile quick --db $(DB) --resume
	$(BIN)/revolt analyze --db $(DB) --all --out $(OUT)

# BENCH_ARGS: options of scripts/bench.py (docs/PERFORMANCE.md), e.g. a shorter run:
#   make bench BENCH_ARGS="--repeats 1 --set-robots 12"
BENCH_ARGS ?=

bench: $(STAMP)
	$(BIN)/python scripts/bench.py $(BENCH_ARGS)

clean:
	rm -rf $(VENV) .venv-lock .pytest_cache .mypy_cache .ruff_cache docs/_build
