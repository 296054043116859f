# lmorph: two commands set everything up.
#   make demo   create .venv if missing, install lmorph, run the paper's experiment
#   make test   create .venv if missing, install lmorph with test tools, run the linters (ruff, mypy,
#               lint-imports: the layers of docs/architecture.md) and the whole suite
#   make docs   build the user guide and the API reference into site/ (offline, warnings are errors)
#               (the browser tests of lmorph studio need Debian's chromium: apt-get install -y chromium)
#   make test-portable   the suite on other CPU targets and under load (tests/portable.py; not in CI):
#               NUMBA_CPU_NAME=generic OPENBLAS_CORETYPE=Prescott, then haswell/Haswell, then with
#               every core kept busy; PYTEST_ARGS="tests/test_physics.py" runs a part

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: demo test test-portable lint bench docs clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,dask,evolve,studio,frame,docs]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/lmorph run -o runs/demo

test: $(STAMP)
	$(BIN)/ruff check src tests bench
	$(BIN)/ruff format --check src tests bench
	$(BIN)/mypy src
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

test-portable: $(STAMP)
	$(BIN)/python tests/portable.py -q $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check src tests bench
	$(BIN)/ruff format --check src tests bench
	$(BIN)/mypy src
	$(BIN)/lint-imports

docs: $(STAMP)
	$(BIN)/mkdocs build --strict

bench: $(STAMP)
	$(BIN)/python bench/lsystem.py
	$(BIN)/python bench/physics.py
	$(BIN)/python bench/run.py

clean:
	rm -rf $(VENV) build dist site src/*.egg-info .pytest_cache .ruff_cache .numba-portable
