# Two commands a user needs (see README): `make quickstart` and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# torch 2.13 CPU: a wheel on this workplace's disk (else PyPI); any torch >= 2.6 works.
TORCH_SPEC ?= torch==2.13.0

.PHONY: setup quickstart test test-fast test-slow lint format bench assets references docs clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$(TORCH_SPEC)" || $(PY) -m pip install -q "torch>=2.6"
	$(PY) -m pip install -q -e ".[test]"
	touch $@

setup: $(VENV)/.installed

# Train a short phase-1 articulate run on CPU (procedural box, right hand), evaluate it, print the numbers.
quickstart: setup
	$(PY) -m src.train experiment=quickstart

test: setup
	$(PY) -m pytest -q -m "not slow"
	$(PY) -m pytest -q -m slow

test-fast: setup
	$(PY) -m pytest -q

# Lint (CI runs it before the tests): ruff's rules, ruff format's layout and mypy on src/mdp and
# src/eval, as configured in pyproject.toml. `make format` rewrites the code into that layout.
LINT_PATHS := src tests scripts

lint: setup
	$(VENV)/bin/ruff check $(LINT_PATHS)
	$(VENV)/bin/ruff format --check $(LINT_PATHS)
	$(VENV)/bin/mypy

# Rewrite the code into ruff format's layout (imports sorted and wrapped, then formatted).
format: setup
	$(VENV)/bin/ruff check --select I --fix $(LINT_PATHS)
	$(VENV)/bin/ruff format $(LINT_PATHS)

bench: setup
	$(PY) -m src.bench

assets: setup
	$(PY) -m src.assets.hand
	$(PY) -m src.assets.objects

references: setup
	$(PY) -m src.references.synthesize

# The docs site into site/: the configuration reference must match conf/, then a strict build.
docs: setup
	$(PY) -m pip install -q -e ".[docs]"
	$(PY) scripts/config_reference.py --check
	$(VENV)/bin/mkdocs build --strict

clean:
	rm -rf outputs multirun site .pytest_cache
