# The two commands of the README: `make run` (main job) and `make test` (test suite).
# Each prepares .venv from requirements.lock first (quick when already prepared).
VENV ?= .venv
PY := $(VENV)/bin/python
SCENARIO ?= config/case2_inspection.yaml
PYTEST_ARGS ?=

.PHONY: setup run test test-fast lint bench clean

setup:
	@bash scripts/setup_env.sh

run: setup
	@$(VENV)/bin/piperack main

test: setup lint
	@$(PY) -m pytest $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; exit $$rc

# The inner loop: unit tests only (no ROS processes, nothing slow).
test-fast: setup
	@$(PY) -m pytest -m "not ros and not slow" $(PYTEST_ARGS)

# ruff (pyflakes, pycodestyle, import order, the core's docstrings; pyproject.toml), mypy on the pure
# layers, and the layer contract of import-linter (core <- sim/bag/bridge <- nodes <- launch <- cli;
# bench above all).
lint: setup
	@$(VENV)/bin/ruff check src tests
	@$(VENV)/bin/mypy
	@$(VENV)/bin/lint-imports

bench: setup
	@$(VENV)/bin/piperack bench --out bench/results/full.json --doc docs/PERFORMANCE.md

clean:
	rm -rf $(VENV) build install log

# Generated reports are an explicit step: the fault suite writes docs/RELIABILITY.md only here.
.PHONY: report
report: setup
	@PIPERACK_RELIABILITY_REPORT=docs/RELIABILITY.md $(PY) -m pytest tests/faults $(PYTEST_ARGS)
