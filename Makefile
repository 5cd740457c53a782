# The two commands of the README: `make run` (main job) and `make test` (test suite).
# Each prepares .venv from requirements.lock first (quick when already prepared).
VENV ?= .venv
# Bytecode caching stays on below, whatever the environment says: the suite starts hundreds of Python
# processes (nodes, launchers, CLI calls), and with PYTHONDONTWRITEBYTECODE set each of them compiles
# every piperack module it imports again and pytest rewrites the asserts of every test module again in
# each session (collecting the suite: 7.6 s of CPU without the caches, 3.7 s with them).
unexport PYTHONDONTWRITEBYTECODE
PY := $(VENV)/bin/python
SCENARIO ?= config/case2_inspection.yaml
PYTEST_ARGS ?=

.PHONY: setup run test test-fast lint bench figures clean

setup:
	@bash scripts/setup_env.sh

run: setup
	@$(VENV)/bin/piperack main

# Two sessions (tests/conftest.py): every test not marked exclusive on PYTEST_WORKERS workers
# (pytest-xdist), then the exclusive ones (realtime runs, runs under a CPU hog) alone on the machine.
# Each session alone may select nothing (exit 5, e.g. PYTEST_ARGS=tests/core); both together may not.
# The exclusive session takes the parallel session's Case-1 run (PIPERACK_CASE1_REFERENCE, tests/conftest.py)
# as its undisturbed reference instead of running it again.
# Lint runs beside the parallel session (its output shown once that session ends; a lint failure stops
# `make test` before the exclusive session, which has the machine alone): mypy's 10-15 s on one core no
# longer come before the tests.
PYTEST_WORKERS ?= 2
# The wall time of lint and both sessions (set-up excluded) is printed at the end, pass or fail.
test: setup
	@start=$$(date +%s); lint_out=$$(mktemp); shared=$$(mktemp -d); \
	export PIPERACK_CASE1_REFERENCE=$$shared/case1; \
	( ( $(LINT) ) >$$lint_out 2>&1 & lint=$$!; \
	  $(PY) -m pytest -n $(PYTEST_WORKERS) --dist loadgroup --no-loadscope-reorder -m "not exclusive" $(PYTEST_ARGS); \
	  rc1=$$?; wait $$lint; rc0=$$?; cat $$lint_out; rm -f $$lint_out; \
	  if [ $$rc0 -ne 0 ]; then echo "make test: lint failed (exit $$rc0)" >&2; exit $$rc0; fi; \
	  if [ $$rc1 -ne 0 ] && [ $$rc1 -ne 5 ]; then exit $$rc1; fi; \
	  $(PY) -m pytest -m exclusive $(PYTEST_ARGS); rc2=$$?; \
	  if [ $$rc2 -ne 0 ] && [ $$rc2 -ne 5 ]; then exit $$rc2; fi; \
	  if [ $$rc1 -eq 5 ] && [ $$rc2 -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi ); \
	rc=$$?; rm -rf $$shared; echo "make test: $$(( $$(date +%s) - start )) s of wall time (lint and tests, set-up excluded), exit $$rc"; \
	exit $$rc

# The inner loop: unit tests only (no ROS processes, nothing slow).
test-fast: setup
	@$(PY) -m pytest -m "not ros and not slow" $(PYTEST_ARGS)

# ruff (pyflakes, pycodestyle, import order, the core's docstrings; pyproject.toml), mypy on the pure
# layers, and the layer contract of import-linter (core <- sim/bag/bridge <- nodes <- launch <- cli;
# bench above all).
LINT = $(VENV)/bin/ruff check src tests && $(VENV)/bin/mypy && $(VENV)/bin/lint-imports
lint: setup
	@$(LINT)

bench: setup
	@$(VENV)/bin/piperack bench --out bench/results/full.json --doc docs/PERFORMANCE.md

# The README's pictures, docs/img/*.png: a full lockstep Case-2 run recorded to a bag (a few minutes),
# then `piperack analyze BAG --png` draws the pressing frame and Fig. 9 from it.
FIGURES_RUN ?= runs/figures
figures: setup
	@rm -rf $(FIGURES_RUN) && \
	$(VENV)/bin/piperack run config/case2_inspection.yaml --mode lockstep --quiet \
	    --run-dir $(FIGURES_RUN) --bag-dir $(FIGURES_RUN)/bags && \
	$(VENV)/bin/piperack analyze $(FIGURES_RUN)/bags/case2_inspection-* --png docs/img

clean:
	rm -rf $(VENV) build install log

# Generated reports are an explicit step: the fault suite writes docs/RELIABILITY.md only here.
.PHONY: report
report: setup
	@PIPERACK_RELIABILITY_REPORT=docs/RELIABILITY.md $(PY) -m pytest tests/faults $(PYTEST_ARGS)
