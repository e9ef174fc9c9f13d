# demcal — `make demo` and `make test` are all a new user needs (Python 3.11+ and pip).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
DEMCAL := $(VENV)/bin/demcal
STAMP  := $(VENV)/.installed
RUNS   := runs

.PHONY: install test demo bench bench-lammps clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

$(STAMP): $(PY) pyproject.toml
	$(PY) -m pip install -q -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q -n 2 tests

# The whole chain on the bundled examples: photos → AoR; one DEM AoR test; a small
# calibration campaign (screening → response surface → optimizer → verification).
demo: $(STAMP)
	$(DEMCAL) demo
	$(DEMCAL) repose examples/repose_quick.toml --out $(RUNS)/repose_quick
	$(DEMCAL) calibrate examples/campaign_demo.toml --out $(RUNS)/campaign_demo
	@echo "report: $(RUNS)/campaign_demo/report.html   heap: $(RUNS)/repose_quick/heap_side.png"

# Benchmarks print their figures and update benchmarks/RESULTS.md (quiet machine please).
bench: $(STAMP)
	$(PY) benchmarks/bench_aor.py
	$(PY) benchmarks/bench_repose.py --skip-paper
	$(PY) benchmarks/bench_campaign.py
	$(PY) benchmarks/bench_engine.py --skip-lammps

# The engine benchmark side by side with LAMMPS (optional extra: lammps + mpich from PyPI).
bench-lammps: $(STAMP)
	$(PY) -m pip install -q -e ".[test,lammps]"
	$(PY) benchmarks/bench_engine.py

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache
