# chugo_vehicle — the two commands a user needs: `make demo` and `make test`.
# Both create (or reuse) the virtual environment in .venv from the pinned requirements.lock.

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
LOCK := requirements.lock
LOCK_HASH := $(shell sha256sum $(LOCK) setup.py | sha256sum | cut -c1-16)
STAMP := $(VENV)/.installed-$(LOCK_HASH)
BIN := $(VENV)/bin

# DDS stays on loopback, and every invocation gets its own domain unless the caller chose one.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( ($$$$ % 100) + 100 )))
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export PYTHONDONTWRITEBYTECODE := 1

PYTEST_ARGS ?=
# make demo: 8 runs per cell and per step height (docs/evaluation.md); override e.g.
# DEMO_ARGS="--runs 2 --no-sweep" for a quick look.
DEMO_ARGS ?= --runs 8

.PHONY: demo test venv bench lint clean

venv: $(STAMP)

$(STAMP): $(LOCK) setup.py
	@if [ ! -x $(BIN)/python ]; then $(PYTHON) -m venv $(VENV); fi
	@rm -f $(VENV)/.installed-*
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r $(LOCK)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@touch $@

test: $(STAMP)
	$(BIN)/python -m pytest $(PYTEST_ARGS)

demo: $(STAMP)
	rm -rf runs/demo   # a rerun replaces the last demo (its bags would be refused)
	$(BIN)/chugo experiment --name demo $(DEMO_ARGS)

bench: $(STAMP)
	$(BIN)/python bench/kinematics_bench.py

lint: $(STAMP)
	$(BIN)/python -m pytest test/test_lint.py

clean:
	rm -rf $(VENV) build install log
