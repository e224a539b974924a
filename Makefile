# revolt: the two set-up commands are `make run` (a small evolution plus its figures)
# and `make test`. Both install what they need first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DB ?= results.db
OUT ?= figures

.PHONY: install test lint run bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip >/dev/null
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/pytest -q

lint: $(STAMP)
	$(BIN)/ruff check revolt tests scripts
	$(BIN)/ruff format --check revolt tests scripts
	$(BIN)/mypy

run: $(STAMP)
	$(BIN)/revolt evolve --config experiments.toml --profile quick --db $(DB) --resume
	$(BIN)/revolt analyze --db $(DB) --all --out $(OUT)

bench: $(STAMP)
	$(BIN)/python scripts/bench.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
