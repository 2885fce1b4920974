# granchan: `make run` (the default config) and `make test` (the test suite) are
# all a new user needs; both create .venv from pyproject.toml on first use.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
GRANCHAN := $(VENV)/bin/granchan
STAMP := $(VENV)/.installed-stamp
TEST_STAMP := $(VENV)/.test-stamp
CONFIG ?= configs/hex121.toml

.DEFAULT_GOAL := help
.PHONY: help install run test test-fast test-slow bench clean

# Each description is wrapped to fit 80 columns (2 + 18 + 1 + 59), continued under itself.
help:  ## list the targets
	@grep -E '^[a-zA-Z0-9_%-]+:.*?## ' $(MAKEFILE_LIST) | sort | \
	  awk 'BEGIN {FS = ":.*?## "; width = 59}; \
	    {n = split($$2, word, " "); line = ""; name = $$1; \
	     for (i = 1; i <= n; i++) { \
	       if (line != "" && length(line) + 1 + length(word[i]) > width) { \
	         printf "  %-18s %s\n", name, line; name = ""; line = word[i] } \
	       else { line = (line == "" ? word[i] : line " " word[i]) } } \
	     printf "  %-18s %s\n", name, line}'

# Two stamps: granchan itself (what `make run`, the figures and the benchmarks need),
# and the test and Dask extras on top (`make test`; pip's install of those extras
# takes as long again, about 20 s here, so a first `make run` does without them).
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	@touch $(STAMP)

$(TEST_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,dask]'
	@touch $(TEST_STAMP)

install: $(TEST_STAMP)  ## create .venv and install granchan with its test dependencies

run: $(STAMP)  ## simulate the default config (CONFIG=configs/hex121.toml)
	$(GRANCHAN) run $(CONFIG)

# The suite is CPU-bound and these machines have 2 cores: pytest-xdist runs it in
# TEST_JOBS processes (TEST_JOBS=1 make test: one). --durations lists the slowest.
TEST_JOBS ?= 2
# the figures' own 11 runs: in one process (it runs beside the report's JOBS workers)
FIGURE_RUN_JOBS ?= 1
test: $(TEST_STAMP)  ## the whole test suite, slow validations included (what CI runs)
	$(PY) -m pytest -q -n $(TEST_JOBS) --durations=15

test-fast: $(TEST_STAMP)  ## the test suite without the slow validations
	$(PY) -m pytest -m "not slow" -q

test-slow: $(TEST_STAMP)  ## only the slow validations (the paper's full set-ups)
	$(PY) -m pytest -m slow -q

# The documentation site: the `docs` extra (mkdocs, mkdocs-material, mkdocstrings)
# goes into .venv here only, not in `make install` / `make test` (CI needs none of it).
DOCS_STAMP := $(VENV)/.docs-stamp
$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[docs]'
	@touch $@

.PHONY: docs
docs: $(DOCS_STAMP)  ## the documentation site in site/ (mkdocs, strict)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

bench: $(STAMP)  ## solver benchmarks (prints ns per bead per step)
	$(PY) benchmarks/solver.py

.PHONY: bench-scale bench-sweep bench-integrators
bench-scale: $(STAMP)  ## ns per particle-step and bytes per bead for N = 1e3..1e6, RK4/Verlet, serial/threaded
	$(PY) benchmarks/scale.py

bench-sweep: $(STAMP)  ## sweep throughput (runs per minute) of the 1-2-1 set-up, 1 and 2 workers
	$(PY) benchmarks/sweep.py

bench-integrators: $(STAMP)  ## velocity Verlet vs RK4: errors and cost vs dt (docs/integrators.md)
	$(PY) benchmarks/integrators.py

# --- The paper's figures and the reproduction report -------------------------
# configs -> runs (the content-addressed cache, keyed by resolved config + code)
# -> figures. A figure is redrawn when its configs, the simulation code or the
# plotting code change; the cache then re-simulates only the runs whose config
# or code changed.
JOBS ?= 2
CACHE ?= .cache/runs
FIG_DIR := figures
FIG_NAMES := fig3 fig4 fig5 fig6 fig7 fig8 fig9 fig10 fig11 fig12 fig13
FIGURES := $(FIG_NAMES:%=$(FIG_DIR)/%.png)
# The same files granchan.batch.cache.code_digest() hashes into the cache key: one
# definition (granchan/batch/code_files.py, standard library only) for both.
SIM_CODE := $(shell $(PYTHON) granchan/batch/code_files.py)
PLOT_CODE := $(wildcard granchan/figures/*.py granchan/analysis/*.py) granchan/batch/cache.py \
  granchan/io/measured.py granchan/cli/plot.py
CHAIN_CONFIGS := configs/chain64.toml configs/chain64-undamped.toml
VARIANT_CONFIGS := $(addprefix configs/hex121-,axial.toml rotational.toml axial-damping.toml \
  rotational-damping.toml)
SPEED_CONFIGS := configs/hex121.toml
RUNS_STAMP := $(CACHE)/.figure-runs

.PHONY: figures figure-images report clean-figures $(FIG_NAMES)

# (the figures' runs and drawing go on while the report runs: it reads the figures' runs
# last, by when they are in the cache)
figures:  ## every paper figure (figures/fig3.png ... fig13.png) and figures/REPORT.md
	@$(MAKE) --no-print-directory -j2 figure-images $(FIG_DIR)/REPORT.md

figure-images: $(FIGURES)

report: $(FIG_DIR)/REPORT.md  ## figures/REPORT.md: the paper's numbers vs granchan's, and the open-choices study

# All runs the figures need, simulated JOBS at a time before any figure is drawn.
$(RUNS_STAMP): $(CHAIN_CONFIGS) $(VARIANT_CONFIGS) $(SPEED_CONFIGS) $(SIM_CODE) | $(STAMP)
	$(GRANCHAN) plot all --runs-only --jobs $(FIGURE_RUN_JOBS) --cache $(CACHE)
	@touch $@

# Every figure in one process (a process per figure spent ~2 s each on start-up
# and imports); `make fig6` and the other aliases draw them all too.
$(FIGURES) &: $(CHAIN_CONFIGS) $(VARIANT_CONFIGS) $(SPEED_CONFIGS) $(SIM_CODE) $(PLOT_CODE) \
  | $(RUNS_STAMP)
	$(GRANCHAN) plot all -o $(FIG_DIR) --cache $(CACHE) --quiet

$(FIG_DIR)/REPORT.md: $(CHAIN_CONFIGS) $(VARIANT_CONFIGS) $(SPEED_CONFIGS) $(SIM_CODE) \
  configs/chain64-plastic.toml configs/hex121-plastic.toml \
  $(PLOT_CODE) $(wildcard granchan/report/*.py) | $(STAMP)
	$(PY) -m granchan.report -o $@ --cache $(CACHE) --jobs $(JOBS)

$(FIG_NAMES): %: $(FIG_DIR)/%.png
fig3:  ## Fig 3: 1D chain force profiles, inset peak force (figures/fig3.png)
fig4:  ## Fig 4: 1D chain energy, undamped vs damped
fig5:  ## Fig 5: 1-2-1 force profiles at the neck sensors, four variants
fig6:  ## Fig 6: 1-2-1 peak force vs sensor position
fig7:  ## Fig 7: 1-2-1 wave speed vs sensor position
fig8:  ## Fig 8: wave speed vs peak force, five striker speeds, power laws
fig9:  ## Fig 9: 1-2-1 translational kinetic energy
fig10:  ## Fig 10: 1-2-1 potential energy
fig11:  ## Fig 11: 1-2-1 translational energy, rotational share shaded
fig12:  ## Fig 12: translational energy / E0, five striker speeds
fig13:  ## Fig 13: rotational energy / E0, five striker speeds

clean-figures:  ## remove the figure images and the run cache (keeps figures/REPORT.md)
	rm -rf $(CACHE) $(FIG_DIR)/*.png $(FIG_DIR)/*.pdf $(FIG_DIR)/*.svg

clean:  ## remove runs and caches (keeps .venv)
	rm -rf runs .pytest_cache
	find granchan -name '__pycache__' -type d -prune -exec rm -rf {} +

# --- LAMMPS (granchan lammps; docs/lammps.md) ----------------------------------
# The LAMMPS tests run in CI: `make test` installs Debian's lammps (and its mpirun)
# where `lmp` is missing (CI runs as root with Debian's mirror).
.PHONY: lammps bench-lammps
lammps:  ## install LAMMPS (Debian's lammps package) if `lmp` is not on PATH
	@command -v lmp >/dev/null 2>&1 || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq lammps >/dev/null; }
	@command -v lmp >/dev/null 2>&1 || { echo "make lammps: could not install LAMMPS (lmp)"; exit 1; }

test test-fast test-slow: | lammps

bench-lammps: $(STAMP) lammps  ## cost per bead per step, granchan vs LAMMPS on 1 and 2 MPI ranks (docs/lammps.md)
	$(PY) benchmarks/lammps.py

.PHONY: plasticity
# Issue 16: Hertz vs Thornton's elastic-plastic contacts: a section of figures/REPORT.md
plasticity: $(FIG_DIR)/REPORT.md  ## the plasticity section of figures/REPORT.md (Thornton vs Hertz peaks, Fig 8 exponents)

.PHONY: bench-ensemble
bench-ensemble: $(STAMP)  ## ensemble runs (simulate_many): ns per bead-step-run for B = 1..128 on 1 and 2 threads, runs/min, bytes/bead
	$(PY) benchmarks/ensemble.py

# --- Fits: are the error bars honest? (docs/fitting.md) ----------------------
.PHONY: bench-fit-coverage bench-peak-bias bench-posterior-coverage bench-sweep-resume wall-friction
bench-fit-coverage: $(STAMP)  ## fit coverage, bias and wall time on lab-like synthetic data (20 sets per case; ~20 min)
	PYTHONPATH=. $(PY) benchmarks/fit_coverage.py --sets 20

bench-posterior-coverage: $(STAMP)  ## posterior intervals' coverage (40 sets, ~8 min)
	PYTHONPATH=. $(PY) benchmarks/posterior_coverage.py --sets 40

bench-sweep-resume: $(STAMP)  ## a sweep stopped by Ctrl-C at 60%, rerun: its cost, files compared
	$(PY) benchmarks/sweep_resume.py

bench-peak-bias: $(STAMP)  ## bias of the measured-peak estimators at 0.5% white noise, 1 us sampling
	PYTHONPATH=. $(PY) benchmarks/peak_bias.py

wall-friction: $(FIG_DIR)/REPORT.md  ## the bead-wall friction that best reproduces the paper's 1-2-1 energy shares (a REPORT.md section)

.PHONY: bench-bigruns
bench-bigruns: $(STAMP)  ## big runs: peak memory 5 vs 100 frames at 1e6 beads, checkpoint write at 1e5, XDMF size
	$(PY) benchmarks/bigruns.py

# --- Validation against the field's analytic results (issue 25) ---------------
# Always re-run (a few seconds): the exit code says whether every case is within
# its tolerance, and a failing report must not look up to date on the next make.
.PHONY: validate validate-quick
validate: $(STAMP)  ## docs/validation.md: every analytic case of granchan validate, with figures
	$(GRANCHAN) validate -o docs

validate-quick: $(STAMP)  ## granchan validate --quick (every family, fewer runs; prints the table)
	$(GRANCHAN) validate --quick
