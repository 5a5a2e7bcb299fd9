# rubble: `make run` and `make test` install whatever is missing first (see scripts/setup.sh).
SHELL := /bin/bash
.DEFAULT_GOAL := help

VENV := .venv
BIN  := $(VENV)/bin

# OpenMPI refuses to run as root and to oversubscribe cores unless told; tests and runs inherit these.
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_rmaps_base_oversubscribe := 1
# and no core binding: each mpirun would pin its rank 0 to core 0, so runs side by side shared a core
export OMPI_MCA_hwloc_base_binding_policy := none

# What `make run` starts: the API, one worker and (when nothing listens on the broker's port) a
# Redis of its own on loopback, on embedded defaults (SQLite under ./data). It prints the URL.
RUN_CMD ?= $(BIN)/rubble serve --redis --worker

.PHONY: help setup test lint run bench clean

help:
	@echo "make run    install what is missing, then serve the API + worker ($(RUN_CMD))"
	@echo "make test   install what is missing, then ruff, mypy and pytest"
	@echo "make setup  only install (apt packages, .venv, native build)"
	@echo "make lint   ruff and mypy only"
	@echo "make bench  benchmarks (see bench/README.md)"
	@echo "make clean  remove build outputs and caches (keeps .venv)"

setup:
	@bash scripts/setup.sh

lint: setup
	$(BIN)/ruff check .
	$(BIN)/mypy

# The viewer tests keep their screenshots here (a test artifact, not committed).
test: export RUBBLE_VIEWER_SHOTS ?= $(CURDIR)/tests/artifacts/viewer
test: setup
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/pytest -q

run: setup
	$(RUN_CMD)

bench:
	@echo "benchmarks are not wired into make yet; see bench/README.md"

clean:
	rm -rf build .pytest_cache .mypy_cache .ruff_cache *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
