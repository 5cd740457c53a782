# The two commands of the README: `make run` (main job) and `make test` (test suite).
# Each prepares .venv from requirements.lock first (quick when already prepared).
VENV ?= .venv
PY := $(VENV)/bin/python
SCENARIO ?= config/case2_inspection.yaml
PYTEST_ARGS ?=

.PHONY: setup run test bench clean

setup:
	@bash scripts/setup_env.sh

run: setup
	@$(VENV)/bin/piperack main

test: setup
	@$(PY) -m pytest $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; exit $$rc

bench: setup
	@$(VENV)/bin/piperack bench --out bench/results/full.json --doc docs/PERFORMANCE.md

clean:
	rm -rf $(VENV) build install log

# Generated reports are an explicit step: the fault suite writes docs/RELIABILITY.md only here.
.PHONY: report
report: setup
	@PIPERACK_RELIABILITY_REPORT=docs/RELIABILITY.md $(PY) -m pytest tests/faults $(PYTEST_ARGS)
