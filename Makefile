# SPADER Cell: every target sets up what it needs by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install test bench lint check-plan clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: install
	$(BIN)/ruff check service gateway models simulator tests bench
	$(BIN)/mypy
	$(BIN)/python -m pytest -q
	$(BIN)/python ../shared/checks/check_plan.py --cmd "$(BIN)/spader plan" 2>/dev/null || test ! -f ../shared/checks/check_plan.py

check-plan: install
	$(BIN)/python ../shared/checks/check_plan.py --cmd "$(BIN)/spader plan"

bench: install
	$(BIN)/python -m bench.run --out docs/benchmarks.md

lint: install
	$(BIN)/ruff check service gateway models simulator tests bench
	$(BIN)/mypy

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .mypy_cache .ruff_cache
