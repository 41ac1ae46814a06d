# URA: two commands for a fresh machine (see README.md).
#   make run   -> bootstrap .venv from requirements.lock, run the default scenario headless into out/
#   make test  -> the same environment, run the pytest suite
#   make lock  -> regenerate requirements.lock from pyproject.toml (+ requirements-build.in)
PYTHON ?= python3
VENV ?= .venv
OUT ?= out
SCENARIO ?= dual_panda_pick_place
# one pytest worker per CPU (pytest-xdist), a test file per worker at a time: the default run
# takes about half the time on two cores. PYTEST_ARGS= runs serially.
PYTEST_ARGS ?= -n auto --dist loadfile
LOCK := requirements.lock
PIP_TOOLS := pip-tools==7.7.0
BIN := $(VENV)/bin

.PHONY: run test lint bench lock clean-venv

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# The whole environment comes from the lock (every package pinned and hash-checked, no
# dependency resolution at install time); URA itself is then installed editable without
# build isolation, with the locked setuptools. Reinstalled when the lock or pyproject changes.
$(VENV)/.installed: $(LOCK) pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --require-hashes --no-deps -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	# setuptools leaves ura.egg-info in the checkout; from here it would shadow the installed
	# metadata (the entry points `ura bench` is registered with) whenever they change
	rm -rf ura.egg-info
	$(BIN)/python -m pip check
	touch $@

# OctoPrint's Virtual Printer, the independent Marlin board of tests/test_marlin_independent.py,
# in an environment of its own (its web-stack pins differ from URA's lock); the test runs it
# as a separate process on ptys. Skipped by the test, with the reason, when absent.
OCTO_VENV := $(VENV)-octoprint
OCTO_LOCK := requirements-octoprint.lock

$(OCTO_VENV)/.installed: $(OCTO_LOCK)
	$(PYTHON) -m venv $(OCTO_VENV)
	$(OCTO_VENV)/bin/python -m pip install --quiet --disable-pip-version-check --require-hashes --no-deps -r $(OCTO_LOCK)
	$(OCTO_VENV)/bin/python -m pip check
	touch $@

run: $(VENV)/.installed
	mkdir -p $(OUT)
	URA_MEASURE_REPLAY=1 $(BIN)/ura sim $(SCENARIO) --out $(OUT) --json > $(OUT)/$(SCENARIO).json
	@cat $(OUT)/$(SCENARIO).json

test: $(VENV)/.installed $(OCTO_VENV)/.installed
	URA_OCTOPRINT_PYTHON=$(CURDIR)/$(OCTO_VENV)/bin/python $(BIN)/python -m pytest $(PYTEST_ARGS)

lint: $(VENV)/.installed
	$(BIN)/ruff check .

bench: $(VENV)/.installed
	$(BIN)/ura bench station --json

# Keeps the current pins that still satisfy pyproject.toml; `make lock UPGRADE=1` moves every
# package to the newest allowed release. The lock is for CPython 3.11 on Linux x86-64 (CI's
# platform); the self-reference of the `dev` extra (ura[test]) is dropped from it.
lock:
	$(PYTHON) -m venv $(VENV)-lock
	$(VENV)-lock/bin/python -m pip install --quiet $(PIP_TOOLS)
	$(VENV)-lock/bin/pip-compile --quiet --generate-hashes --allow-unsafe --strip-extras \
	  --extra dev --no-emit-index-url --no-emit-find-links $(if $(UPGRADE),--upgrade) \
	  --output-file $(LOCK) pyproject.toml requirements-build.in
	$(VENV)-lock/bin/pip-compile --quiet --generate-hashes --allow-unsafe --strip-extras \
	  --no-emit-index-url --no-emit-find-links $(if $(UPGRADE),--upgrade) \
	  --output-file $(OCTO_LOCK) requirements-octoprint.in
	sed -i '/^# WARNING: pip install will require/,/# via ura (pyproject.toml)$$/d' $(LOCK)
	! grep -n '^ura @' $(LOCK)

clean-venv:
	rm -rf $(VENV) $(VENV)-lock $(OCTO_VENV)
