# Quick start: `make demo`, then `make test`. Both create .venv on first use and install the
# versions tested, from the lock in requirements/ (refresh it with `make lock`).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
LOCK := requirements/lock.txt
TEST_LOCK := requirements/test.txt
# The newest releases of everything, no lock: a machine installing tropha next year.
LATEST := .venv-latest
# What must hold on the newest releases too: the shipped logs replay, the README's examples run,
# the figures the README gives are reached.
LATEST_TESTS := tests/dock/test_replay.py tests/docs tests/dock/test_docking_sim.py \
	tests/bank/test_coil_figures.py tests/vision/test_calibration.py tests/logs tests/dock/test_plateau.py

.PHONY: demo test test-latest lint typecheck bench lock mutation clean

define check_python
	@$(1) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 10) else "tropha needs Python 3.10 or newer, $(1) is " + sys.version.split()[0] + ": run make PYTHON=python3.11 (or another 3.10+)")'
endef

$(STAMP): $(LOCK) setup.cfg pyproject.toml
	$(call check_python,$(PYTHON))
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $@

$(TEST_STAMP): $(STAMP) $(TEST_LOCK)
	$(BIN)/python -m pip install --quiet -r $(TEST_LOCK)
	touch $@

demo: $(STAMP)
	$(BIN)/python -m tropha_cli.cli.demo out/demo out/demo/demo.mcap

lint: $(TEST_STAMP)
	$(BIN)/ruff check tropha_cli tests benchmarks
	$(BIN)/ruff format --check tropha_cli tests benchmarks
	$(BIN)/lint-imports --no-cache  # the layers of the house (setup.cfg [importlinter])

typecheck: $(TEST_STAMP)
	$(BIN)/mypy

test: lint typecheck
	$(BIN)/python -m pytest

test-latest:
	$(call check_python,$(PYTHON))
	rm -rf $(LATEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/python -m pip install --quiet --upgrade pip
	$(LATEST)/bin/python -m pip install --quiet --upgrade -e '.[test]'
	$(LATEST)/bin/python -m pip list --format=freeze | grep -iE '^(numpy|opencv|mcap|scipy)'
	$(LATEST)/bin/python -m pytest $(LATEST_TESTS)

bench: $(TEST_STAMP)
	$(BIN)/python benchmarks/run.py

# Refresh the lock: the newest releases setup.cfg's ranges admit, for every Python from 3.10 on
# (one universal file; markers pick the version for each Python). Run `make test` and
# `make test-latest` after, and commit requirements/ with the change that needed it.
lock: $(STAMP)
	$(BIN)/python -m pip install --quiet uv
	$(BIN)/uv pip compile setup.cfg --universal --python-version 3.10 --upgrade \
		-o $(LOCK)
	$(BIN)/uv pip compile setup.cfg --universal --python-version 3.10 --upgrade --extra test \
		-c $(LOCK) -o $(TEST_LOCK)

clean:
	rm -rf $(VENV) $(LATEST) out bench-out build mutants *.egg-info

# Mutation testing of the files named in setup.cfg's [mutmut] (tens of minutes; not in CI). The
# survivors are listed by `$(BIN)/mutmut results`; each must be harmless or get a test.
mutation: $(TEST_STAMP)
	$(BIN)/python -m pip install --quiet 'mutmut==3.8.1'
	$(BIN)/python -m tropha_cli sim prepare out/mutation-world > /dev/null
	TROPHA_TEST_WORLD=$(CURDIR)/out/mutation-world TROPHA_TEST_DATA=$(abspath ../shared/data) \
		$(BIN)/mutmut run --max-children 2
	$(BIN)/mutmut results
