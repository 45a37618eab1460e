# ccdmpc - one local virtual environment, made from requirements.lock (the pinned versions
# of every dependency, dev tools included) when it or pyproject.toml changes.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: run validation test test-all bench tables short-studies studies export reruns prune \
	cross-evaluation robustness lint docs clean clean-numba bev-validation \
	bev-study bev-tables study-results robust-study

$(STAMP): pyproject.toml requirements.lock
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.lock
	$(PY) -m pip install --quiet --no-deps -e ".[dev]"
	touch $(STAMP)

# The main job: the Section V.B validation of the base design over the full UDDS, then
# its variants in experiments/validation/ on 2 workers (ablation, phi_2 = 0.4, rtol 1e-6
# reruns, a second design); writes results/validation/ and results/validation.md.
# About 1.5 minutes here (10 s for the base run).
run: $(STAMP)
	$(PY) -m ccdmpc.cli run-main

validation: run

test: $(STAMP)
	$(PY) -m pytest

test-all: $(STAMP)
	$(PY) -m pytest -m ""

# Full benchmark: the MPC call part by part, whole-UDDS evaluations for each phi_1, the
# throughput runs, the plant-accuracy table (docs/performance.md). Comparisons need other
# checkouts: make a baseline of the version you choose with `git worktree add ../base
# COMMIT` and name it in BENCH_ARGS, e.g. against it and a second checkout ../main:
# make bench BENCH_ARGS="--repeats 2 --compare ../main ../base --parts-clocks cpu \
#     --whole-vs ../base --whole-rounds 3"        (about 15 minutes here)
# A quick look: make bench BENCH_ARGS="--until 60 --repeats 1 --parallel-evals 4"
# Only the whole simulate process against another checkout (printed, nothing written):
# make bench BENCH_ARGS="--only whole --whole-vs ../base"
BENCH_ARGS ?=
bench: $(STAMP)
	$(PY) benchmarks/run_benchmarks.py --out results/benchmarks.md $(BENCH_ARGS)

# Tables 3-5, the fronts' compromise picks and Fig. 7 from the store, and results/robust.md
# (the cross-evaluation) when the store has the robust study: only reads it (the reruns'
# ranges come from `make reruns` and `make cross-evaluation`; cells without them say so).
tables: $(STAMP)
	$(PY) -m ccdmpc.cli tables --so-far plant_only

# The paper's studies on the full UDDS, resumably, in this order: plant_only (GA 60 x 30),
# sequential (30 x 10 from the plant-only optimum), simultaneous (90 x 20), pareto
# (NSGA-II over J_st, J_sc, J_en, J_size) and pareto_2obj; then the tables. After each
# study (finished, interrupted or failed) its rows are appended to the text export
# $(EXPORT), which is what gets committed while a study runs (docs/long-runs.md).
# Interrupt at any time; `make studies` again continues where it stopped.
STORE  := results/studies.sqlite
EXPORT := results/studies.jsonl
STUDIES := plant_only sequential simultaneous pareto pareto_2obj
studies: $(STAMP)
	@for study in $(STUDIES); do \
		$(PY) -m ccdmpc.cli optimize experiments/$$study.toml --resume; status=$$?; \
		$(PY) -m ccdmpc.cli export-store $(STORE) $(EXPORT) || exit 1; \
		test $$status -eq 0 || exit $$status; \
	done
	$(PY) -m ccdmpc.cli tables --so-far plant_only

# The text export of the store, brought up to date (appends only what changed).
export: $(STAMP)
	$(PY) -m ccdmpc.cli export-store $(STORE) $(EXPORT)

# Every design the tables report (initial, optimized plant, sequential, simultaneous, the
# fronts' compromise picks) rerun with the plant at rtol = atol 2e-6, 3e-6, 5e-6 and 7e-6,
# and the four best designs re-simulated once for Figs. 5-6, into the store (resumable; 28
# full-UDDS closed loops at most), then the export.
reruns: $(STAMP)
	$(PY) -m ccdmpc.cli reruns --store $(STORE); status=$$?; \
	$(PY) -m ccdmpc.cli export-store $(STORE) $(EXPORT) || exit 1; exit $$status

# The best designs of plant_only, sequential, simultaneous and robust (each study finished)
# each on UDDS, HWFET and US06 alone, at the studies' plant tolerance and rerun at 2e-6,
# 3e-6, 5e-6 and 7e-6, into the store (resumable; 60 closed loops at most, those the store
# holds under the same key copied), then the export; the report: make tables.
cross-evaluation: $(STAMP)
	$(PY) -m ccdmpc.cli cross-evaluate --store $(STORE); status=$$?; \
	$(PY) -m ccdmpc.cli export-store $(STORE) $(EXPORT) || exit 1; exit $$status

# The robust study (experiments/robust.toml: the simultaneous study with every design scored
# over UDDS, HWFET and US06; GA 90 x 20, about twice a UDDS evaluation each), resumable,
# into the full-cycle store, then the export; its report: make cross-evaluation, make tables.
robust-study: $(STAMP)
	$(PY) -m ccdmpc.cli optimize experiments/robust.toml --resume; status=$$?; \
	$(PY) -m ccdmpc.cli export-store $(STORE) $(EXPORT) || exit 1; exit $$status

# After make studies: the reported designs' reruns and the Figs. 5-6 re-simulations into
# the store (make reruns), the tables (Figs. 5-6 drawn from the store) with every state of
# the four best designs re-simulated into results/trajectories/, and the pareto front
# explored with its compromise pick re-simulated (results/explore/pareto/), and explored
# again with the GA studies' designs pooled into its front (results/explore/pareto_pooled/).
study-results: reruns
	$(PY) -m ccdmpc.cli tables --so-far plant_only --trajectories
	$(PY) -m ccdmpc.cli explore pareto --out results/explore/pareto --resimulate compromise
	$(PY) -m ccdmpc.cli explore pareto --pool plant_only sequential simultaneous \
		--out results/explore/pareto_pooled

# Take the rows of other evaluation versions than this code's out of the store (VACUUM),
# then export (the export gets a delete line for each row gone).
prune: $(STAMP)
	$(PY) -m ccdmpc.cli prune-store $(STORE) --keep-version current
	$(PY) -m ccdmpc.cli export-store $(STORE) $(EXPORT)

# The same studies (and a two-objective Pareto front) on 60 s of UDDS with small
# populations, the reruns of their reported designs: minutes here. Tables and figures ->
# results/short/.
SHORT_STORE := results/studies_short.sqlite
short-studies: $(STAMP)
	$(PY) -m ccdmpc.cli optimize experiments/short/plant_only.toml --resume
	$(PY) -m ccdmpc.cli optimize experiments/short/sequential.toml --resume
	$(PY) -m ccdmpc.cli optimize experiments/short/simultaneous.toml --resume
	$(PY) -m ccdmpc.cli optimize experiments/short/pareto_2obj.toml --resume
	$(PY) -m ccdmpc.cli reruns --store $(SHORT_STORE) --plant-only plant_only_short \
		--sequential sequential_short --simultaneous simultaneous_short \
		--pareto-2obj pareto_2obj_short
	$(PY) -m ccdmpc.cli tables --store $(SHORT_STORE) --out results/short \
		--plant-only plant_only_short --sequential sequential_short \
		--simultaneous simultaneous_short --pareto-2obj pareto_2obj_short --trajectories

# The roughness report: every design of experiments/robustness/designs.csv over the full
# UDDS at the default plant tolerance and four reruns, and the phi_3 sweeps; resumable
# (finished runs are kept in results/robustness/runs/). -> results/robustness.md
robustness: $(STAMP)
	$(PY) -m ccdmpc.cli robustness experiments/robustness/robustness.toml

# The BEV's cross-cycle validation: its base design over UDDS, HWFET and US06 in full at the
# default plant tolerance and four reruns, beside the HEV's base design on the same cycles;
# resumable (finished runs are kept in results/bev/validation/runs/).
# -> results/bev/validation.md
bev-validation: $(STAMP)
	$(PY) -m ccdmpc.cli validate-cycles experiments/bev/validation.toml \
		--out results/bev/validation --report results/bev/validation.md --workers 2

# The BEV's co-design study (experiments/bev/simultaneous.toml, GA 70 x 10 over the full
# UDDS; resumable), the reruns of its initial and best designs at rtol = atol 2e-6, 3e-6,
# 5e-6 and 7e-6, then the text export of its store.
BEV_STORE  := results/bev_studies.sqlite
BEV_EXPORT := results/bev_studies.jsonl
BEV_ROLES  := --plant-only bev_simultaneous --simultaneous bev_simultaneous
bev-study: $(STAMP)
	$(PY) -m ccdmpc.cli optimize experiments/bev/simultaneous.toml --resume; status=$$?; \
	$(PY) -m ccdmpc.cli export-store $(BEV_STORE) $(BEV_EXPORT) || exit 1; \
	test $$status -eq 0 || exit $$status; \
	$(PY) -m ccdmpc.cli reruns --store $(BEV_STORE) $(BEV_ROLES); status=$$?; \
	$(PY) -m ccdmpc.cli export-store $(BEV_STORE) $(BEV_EXPORT) || exit 1; exit $$status

# The BEV study's report from its store: results/bev/study.md
bev-tables: $(STAMP)
	$(PY) -m ccdmpc.cli report bev_simultaneous --store $(BEV_STORE) --out results/bev/study.md

lint: $(STAMP)
	$(PY) -m ruff check ccdmpc problems tests benchmarks

# The documentation site: docs/ and the API reference built from the numpydoc docstrings
# (mkdocs.yml) -> site/. Warnings are errors.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict

# numba's on-disk caches are keyed by each function's own file: after editing a compiled
# helper that another file's compiled function calls, `make clean-numba`
# (docs/performance.md).
clean-numba:
	find ccdmpc -name '*.nbi' -delete -o -name '*.nbc' -delete
	rm -rf "$${CCDMPC_KERNEL_CACHE:-$${XDG_CACHE_HOME:-$$HOME/.cache}/ccdmpc/kernels}"

clean: clean-numba
	rm -rf $(VENV) .pytest_cache site
