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

.PHONY: help setup test lint run bench bench-full clean

help:
	@echo "make run    install what is missing, then serve the API + worker ($(RUN_CMD))"
	@echo "make test   install what is missing, then ruff, mypy and pytest"
	@echo "make setup  only install (apt packages, .venv, native build)"
	@echo "make lint   ruff and mypy only"
	@echo "make bench  the quick benchmarks (minutes): rubble verify -> README's table, energy"
	@echo "make bench-full  also convergence (both break tests) and the 500-scene stability sweep (~1 h)"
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

# Benchmarks write into docs/ (tracked): run them on a clean tree, so their reports name a commit.
# The ensembles of docs/benchmarks/equivalence.md take hours: bench/README.md has their commands.
bench: setup
	$(BIN)/rubble verify --json > docs/verify.json
	$(BIN)/python scripts/verify_table.py
	@echo "bench: rubble verify -> docs/verify.json and README.md's verification table"
	$(BIN)/python bench/bench_energy.py
	@echo "bench: energy -> docs/benchmarks/energy.{md,csv,png}"

bench-full: bench
	$(BIN)/python bench/bench_convergence.py --set numerics.break_test=step \
	    --dts 5e-6 1e-5 2e-5 4.07e-5 8e-5 1.3e-4 2e-4 --name convergence_step
	$(BIN)/python bench/bench_convergence.py --set numerics.break_test=midstep \
	    --dts 5e-6 1e-5 2e-5 4.07e-5 8e-5 1.3e-4 2e-4 --name convergence_midstep
	@echo "bench: convergence -> docs/benchmarks/convergence_{step,midstep}.{md,csv,png}"
	$(BIN)/python bench/bench_stability.py --scenes 500 --seed 23 --workers 2 --out docs/benchmarks
	@echo "bench: stability -> docs/benchmarks/stability.{md,csv,png} and stability_scenes.csv"

clean:
	rm -rf build .pytest_cache .mypy_cache .ruff_cache *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
