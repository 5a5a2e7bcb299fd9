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

.PHONY: help setup test lint run bench bench-full bench-equivalence bench-equivalence-t61 bench-equivalence-n160 bench-deploy bench-calibration bench-loads clean

EQ_SCENE = Scene: T61 physics on a 30 m x 30 m sheet, cone gap 0.5 m, 6 s, one rank, sheet.jitter_m = 1e-5 m, seeds 1-32 (the same seeds in every setting), outputs.bond_frames = false; runs two at a time on one host.

help:
	@echo "make run    install what is missing, then serve the API + worker ($(RUN_CMD))"
	@echo "make test   install what is missing, then ruff, mypy and pytest"
	@echo "make setup  only install (apt packages, .venv, native build)"
	@echo "make lint   ruff and mypy only"
	@echo "make bench  the quick benchmarks (minutes): rubble verify -> README's table, energy"
	@echo "make bench-full  also convergence (both break tests, the options) and the 500-scene stability sweep (~1.5 h)"
	@echo "make bench-equivalence  the ensembles of docs/benchmarks/equivalence.md and speed_*.md (~2 h)"
	@echo "make bench-equivalence-t61  the same on T61's full sheet to 12 s, 8 seeds (~1 h)"
	@echo "make bench-equivalence-n160  the default against the reference protocol at N = 160 (~1.5 h)"
	@echo "make bench-deploy      a sweep of 8 small cases, local and on a one-node Slurm (~2 min, root)"
	@echo "make bench-calibration  the bending calibration of the lattices, reference and field (~15 min)"
	@echo "make bench-loads  the field cases through the service, 3 runs per point -> docs/loads.md (~4 h on 2 cores)"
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
# The ensembles of docs/benchmarks/equivalence.md: 9 settings x 32 seeds and the speed pairs, about 2 h on 2 cores
# (finished runs in build/equivalence are kept: an interrupted call resumes).
bench: setup
	$(BIN)/rubble verify --json > docs/verify.json
	$(BIN)/python scripts/verify_table.py
	@echo "bench: rubble verify -> docs/verify.json and README.md's verification table"
	$(BIN)/python bench/bench_energy.py
	@echo "bench: energy -> docs/benchmarks/energy.{md,csv,png}"
	$(BIN)/python bench/bench_pareto.py --readme
	@echo "bench: error against cost -> docs/benchmarks/pareto.{md,png} and README.md's line per setting"

AUTO_MID = numerics.dt_s=auto numerics.break_test=midstep
REF = reference: dt = 1e-5, step::numerics.dt_s=1e-5 numerics.break_test=step
MIXED = mixed precision at auto
GAP = lattice gap 1e-6 d at auto
FAR = far field, margin 10 m at auto

bench-equivalence: setup
	$(BIN)/python bench/bench_equivalence.py --seeds 1-32 --jobs 2 \
	    --run "reference: dt = 1e-5, step::numerics.dt_s=1e-5 numerics.break_test=step" \
	    --run "auto, midstep (the default)::numerics.dt_s=auto numerics.break_test=midstep" \
	    --run "auto, step (the presets)::numerics.dt_s=auto numerics.break_test=step" \
	    --run "4.07e-5 (20 steps per period), midstep::numerics.dt_s=4.0751e-5 numerics.break_test=midstep" \
	    --run "4.07e-5 (20 steps per period), step::numerics.dt_s=4.0751e-5 numerics.break_test=step" \
	    --run "1.30e-4 (auto before), step::numerics.dt_s=1.30e-4 numerics.break_test=step" \
	    --run "$(MIXED)::$(AUTO_MID) numerics.bond_precision=mixed" \
	    --run "$(GAP)::$(AUTO_MID) numerics.lattice_gap_d=1e-6" \
	    --run "$(FAR)::$(AUTO_MID) numerics.far_field.enabled=true numerics.far_field.margin_m=10" \
	    --ladder "reference: dt = 1e-5, step|auto, step (the presets)|4.07e-5 (20 steps per period), step|1.30e-4 (auto before), step" \
	    --ladder "auto, midstep (the default)|4.07e-5 (20 steps per period), midstep" \
	    --scene "$(EQ_SCENE)"
	@echo "bench: equivalence -> docs/benchmarks/equivalence.{md,csv,png}"
	$(BIN)/python bench/bench_speed.py --pairs 3 --name speed_auto --a "auto, midstep (the default)::$(AUTO_MID)" --b "$(REF)"
	$(BIN)/python bench/bench_speed.py --pairs 3 --name speed_mixed --a "$(MIXED)::$(AUTO_MID) numerics.bond_precision=mixed" --b "$(REF)"
	$(BIN)/python bench/bench_speed.py --pairs 3 --name speed_gap --a "$(GAP)::$(AUTO_MID) numerics.lattice_gap_d=1e-6" --b "$(REF)"
	$(BIN)/python bench/bench_speed.py --pairs 3 --name speed_far --a "$(FAR)::$(AUTO_MID) numerics.far_field.enabled=true numerics.far_field.margin_m=10" --b "$(REF)"
	@echo "bench: speed side by side -> docs/benchmarks/speed_{auto,mixed,gap,far}.{md,csv}"

# The default against the reference protocol at N = 160: equivalence.md's 32 runs of each, extended by
# seeds 33-160 (docs/timestep.md, "The evidence at N = 160"); about 1.5 h on 2 cores
EQ_N160_SCENE = Scene: T61 physics on a 30 m x 30 m sheet, cone gap 0.5 m, 6 s, one rank, sheet.jitter_m = 1e-5 m, outputs.bond_frames = false; seeds 1-32 read from equivalence.md's runs CSVs, seeds 33-160 run by this call seed by seed, both settings in turn.

bench-equivalence-n160: setup
	$(BIN)/python bench/bench_equivalence.py --seeds 33-160 --jobs 2 --runs build/equivalence-n160 \
	    --group "reference: dt = 1e-5, step=docs/benchmarks/equivalence_20steps_runs.csv#reference: dt = 1e-5, step" \
	    --group "auto, midstep (the default)=docs/benchmarks/equivalence_runs.csv#auto, midstep (the default)" \
	    --run "$(REF)" --run "auto, midstep (the default)::$(AUTO_MID)" \
	    --scene "$(EQ_N160_SCENE)" --name equivalence_n160
	@echo "bench: equivalence at N = 160 -> docs/benchmarks/equivalence_n160.{md,csv,png}"

# T61's full sheet (100 m x 50 m) to 12 s, 8 seeds per setting: about an hour on 2 cores
EQ_T61_SCENE = Scene: T61 (100 m x 50 m, 1 layer) to 12 s, one rank, sheet.jitter_m = 1e-5 m, seeds 1-8 (the same seeds in both settings), outputs.bond_frames = false; runs two at a time on one host, seed by seed.

bench-equivalence-t61: setup
	$(BIN)/python bench/bench_equivalence.py --case T61 --duration 12 --seeds 1-8 --jobs 2 \
	    --base-set sheet.jitter_m=1e-5 --base-set outputs.bond_frames=false \
	    --runs build/equivalence-t61 --name equivalence_t61 \
	    --run "reference: dt = 1e-5, step::numerics.dt_s=1e-5 numerics.break_test=step" \
	    --run "auto, midstep (the default)::numerics.dt_s=auto numerics.break_test=midstep" \
	    --scene "$(EQ_T61_SCENE)"
	@echo "bench: equivalence on T61's full sheet -> docs/benchmarks/equivalence_t61.{md,csv,png}"

bench-full: bench
	$(BIN)/python bench/bench_convergence.py --set numerics.break_test=step \
	    --dts 5e-6 1e-5 2e-5 auto 4.07e-5 8e-5 1.3e-4 2e-4 --name convergence_step
	$(BIN)/python bench/bench_convergence.py --set numerics.break_test=midstep \
	    --dts 5e-6 1e-5 2e-5 auto 4.07e-5 8e-5 1.3e-4 2e-4 --name convergence_midstep
	$(BIN)/python bench/bench_convergence.py --set numerics.break_test=midstep --dts 1e-5 auto --jobs 1 \
	    --variant "mixed precision::numerics.bond_precision=mixed" \
	    --variant "lattice gap 1e-6 d::numerics.lattice_gap_d=1e-6" \
	    --variant "far field, margin 10 m::numerics.far_field.enabled=true numerics.far_field.margin_m=10" \
	    --name convergence_options
	@echo "bench: convergence -> docs/benchmarks/convergence_{step,midstep,options}.{md,csv,png}"
	-$(BIN)/python bench/bench_stability.py --scenes 500 --seed 23 --workers 2 --out docs/benchmarks
	@echo "bench: stability -> docs/benchmarks/stability.{md,csv,png} and stability_scenes.csv"
	$(BIN)/python bench/bench_stability_confirm.py --sweep docs/benchmarks --seeds 6 --workers 2
	@echo "bench: the scenes below target, with ensembles -> docs/benchmarks/stability_confirm.{md,csv}"

clean:
	rm -rf build .pytest_cache .mypy_cache .ruff_cache *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

# A sweep of 8 small cases through the service, local executor and a one-node Slurm cluster (issue 27)
bench-deploy: setup
	$(BIN)/python bench/bench_deploy.py --cases 8 --duration 5
	@echo "bench: deploy -> docs/benchmarks/deploy.{md,csv,png}"

# The bending calibration of the reference's and the field cases' lattices (issue 28)
bench-calibration: setup
	$(BIN)/python bench/bench_calibration.py --jobs 2
	@echo "bench: calibration -> docs/benchmarks/calibration.{md,csv}"

# The field cases as one sweep through the service, and the loads report (issue 28)
bench-loads: setup
	$(BIN)/python bench/bench_loads.py --seeds 3 --workers 2
	@echo "bench: field loads -> docs/loads.md, docs/benchmarks/loads_{runs.csv,thickness.png,speed.png}"
