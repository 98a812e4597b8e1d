# The two set-up commands of the README. Both bootstrap .venv/ (Python 3.12) on first use.
VENV := .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE := 1

.PHONY: venv demo test lint bench

venv:
	@bash scripts/bootstrap.sh

## demo: install, then run the main job (collect ph/mh Lift demos, train, benchmark, report)
demo: venv
	$(VENV)/bin/kdpe-gym main-job --out runs/main

## test: install, then run the linter, the docs build and the test suite
test: venv
	$(VENV)/bin/ruff check kdpe_gym tests benchmarks
	$(VENV)/bin/ruff format --check kdpe_gym tests benchmarks
	$(VENV)/bin/mkdocs build --strict
	$(PY) -m pytest

lint: venv
	$(VENV)/bin/ruff check --fix kdpe_gym tests benchmarks
	$(VENV)/bin/ruff format kdpe_gym tests benchmarks
