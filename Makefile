# Quick start: `make demo` and `make test` on a machine with Python 3.11 and make.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-slow lint setup clean readme documented-run

$(BIN)/python:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "make: $(PYTHON) not found; install Python 3.11 or run 'make PYTHON=python3 ...'" >&2; exit 2; }
	$(PYTHON) -m venv $(VENV)

# setuptools announces every editable install with an informational warning ("Editable installation.
# Please be careful with folders ... same name as your package"), which pip >= 25 prints even with
# --quiet; it is filtered by its message alone, so any other warning and every error still show.
QUIET_EDITABLE := PYTHONWARNINGS="ignore:Editable installation:UserWarning"

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(QUIET_EDITABLE) $(BIN)/python -m pip install --quiet -e ".[test,peers,notebook]"
	@$(BIN)/python -m eombench.graph.casadi_reader
	@$(BIN)/python -m eombench.graph.symengine_reader
	@touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(BIN)/eombench demo --robot planar_2r --out demo
	$(BIN)/eombench bench --robots planar_2r,double_pendulum --repeat 2 --out results --quiet
	$(BIN)/eombench scale --n 1..8 --methods newton_euler,general_laws --backends symengine,casadi --out results --quiet
	$(BIN)/eombench report results --out report
	@echo
	@echo "open demo/demo.html (the handout's four methods, one form (10.9); demo/demo.ipynb runs it in Jupyter) and report/index.html (the comparison report)"

# The README's "What it found" and docs/findings.png, computed from the store committed in docs/run/
# (eombench.reports.readme; tests/test_readme.py regenerates the block and compares)
readme: setup
	$(BIN)/python -m eombench.reports.readme docs/run --readme README.md --figure docs/findings.png

# The documented larger run behind the README's findings (about 20 minutes on 2 cores): every method and peer on
# three arms, one repetition, a minute's limit per formation; the random chains to N = 12 (the canonical form); the
# generated code of Newton-Euler and the composite bodies beside Pinocchio's C++; then `make readme`. It resumes: a
# rerun forms only the cells missing from docs/run (give FORCE=--force to form them all again).
documented-run: setup
	$(BIN)/eombench bench --robots planar_2r,puma560,iiwa --repeat 1 --timeout 60 --out docs/run --quiet $(FORCE)
	$(BIN)/eombench scale --n 1..12 --timeout 60 --out docs/run --quiet $(FORCE)
	$(BIN)/eombench evaluate --robots puma560,iiwa --methods newton_euler,crba --backends symengine --out docs/run --quiet
	$(MAKE) readme

# ruff (pyproject.toml's rule set) and the layer contract (import-linter: every import, those inside functions
# included, goes down the layers of core/__init__.py; a cell's process never loads the supervisor). import-linter
# walks one folder per package, so it reads a view of the package laid out as the wheel lays it out
# (tests/package_layout.py: links to core/ and the four rooms)
lint: setup
	$(BIN)/ruff check core methods robots benchmarks reports tests
	$(BIN)/python tests/package_layout.py $(BIN)/lint-imports

# the Pinocchio C++ timing program of `eombench evaluate` (built once per machine, ~2 min, then cached)
test: setup lint
	-@$(BIN)/python -m eombench.benchmarks.codegen.pinocchio_cpp
	$(BIN)/python -m pytest -n 2 --dist worksteal

test-slow: setup
	$(BIN)/python -m pytest -n 2 --dist worksteal -m slow

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis demo results report tests/screenshots
