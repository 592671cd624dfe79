# wmr-casadi: `make test` and `make demo` set everything up on a fresh machine.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
LAB_STAMP := $(VENV)/.installed-lab
DEMO_SCENARIO ?= problems/vehicle_case3_bumps.toml
DEMO_OUT ?= demo_output

.PHONY: install test test-fast fuzz demo bench lab clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m ipykernel install --prefix $(VENV) --name python3 >/dev/null
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

# the edit loop: the tests with no tier marker (pyproject.toml registers them); `make test` runs all
FAST_TIER := not slow and not notebook and not subprocess and not compile
test-fast: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -m "$(FAST_TIER)"

# the generated bad-input suite with a large random budget (`make test` runs a small, fixed one);
# FUZZ_EXAMPLES cases per generator, each in its own `wmr` process
FUZZ_EXAMPLES ?= 300
fuzz: $(STAMP)
	MPLBACKEND=Agg WMR_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) WMR_FUZZ_SUBPROCESS=1 $(BIN)/python -m pytest -q tests/test_fuzz.py

# no BLAS worker threads for the demo: the 30x30 systems gain nothing from them, and they slow
# the process-CPU-clock calls with which CasADi times every model call
demo: $(STAMP)
	MPLBACKEND=Agg OPENBLAS_NUM_THREADS=1 $(BIN)/wmr simulate $(DEMO_SCENARIO) --out $(DEMO_OUT)

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/planner.py
	$(BIN)/python benchmarks/terrain.py
	$(BIN)/python benchmarks/closing.py
	$(BIN)/python benchmarks/explorer.py
	$(BIN)/python benchmarks/rough_planning.py

# JupyterLab (the optional `lab` extra) is large: installed only for `make lab`, behind its own stamp
$(LAB_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test,lab]'
	touch $(LAB_STAMP)

lab: $(LAB_STAMP)
	$(BIN)/jupyter lab notebooks/

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
