# URA: two commands for a fresh machine (see README.md).
#   make run   -> bootstrap .venv, install URA, run the default scenario headless into out/
#   make test  -> bootstrap .venv with the test extras, run the whole pytest suite
PYTHON ?= python3
VENV ?= .venv
OUT ?= out
SCENARIO ?= dual_panda_pick_place
PYTEST_ARGS ?=
BIN := $(VENV)/bin

.PHONY: run test lint bench clean-venv

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Stamps: reinstall when pyproject.toml changes.
$(VENV)/.installed-run: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@ $(VENV)/.installed-run

run: $(VENV)/.installed-run
	mkdir -p $(OUT)
	$(BIN)/ura sim $(SCENARIO) --out $(OUT) --json > $(OUT)/$(SCENARIO).json
	@cat $(OUT)/$(SCENARIO).json

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest $(PYTEST_ARGS)

lint: $(VENV)/.installed-test
	$(BIN)/ruff check .

bench: $(VENV)/.installed-run
	$(BIN)/ura bench station --json

clean-venv:
	rm -rf $(VENV)
