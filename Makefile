# demcal — `make demo` and `make test` are all a new user needs (Python 3.11+ and pip).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
DEMCAL := $(VENV)/bin/demcal
STAMP  := $(VENV)/.installed
RUNS   := runs

LOCK   := requirements.lock
LAMMPS_STAMP := $(VENV)/.installed-lammps
# pip reads the lock as constraints: every package it installs, direct or not, at the lock's
# version. pyproject.toml keeps open ranges for `pip install demcal` into a user's own env.
PIP    := $(PY) -m pip install -q -c $(LOCK)

.PHONY: install test demo bench bench-lammps lock check-lock clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) pip setuptools wheel

$(STAMP): $(PY) pyproject.toml $(LOCK)
	$(PIP) --no-build-isolation -e ".[test]"
	$(PY) tools/check_lock.py $(LOCK)
	touch $(STAMP)

# The LAMMPS reference engine (optional extra `lammps`): the force-for-force checks and the
# command-scene example that calibrates with LAMMPS run in `make test` (and so in CI).
$(LAMMPS_STAMP): $(STAMP)
	$(PIP) --no-build-isolation -e ".[test,lammps]"
	$(PY) tools/check_lock.py $(LOCK)
	touch $(LAMMPS_STAMP)

install: $(STAMP)

# Two test processes on two cores: BLAS threads inside each only oversubscribe the cores
# (the small GP and regression solves ran ~20 % slower with OpenBLAS's 2 threads each).
test: $(LAMMPS_STAMP)
	OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \
	LD_LIBRARY_PATH=$(CURDIR)/$(VENV)/lib$${LD_LIBRARY_PATH:+:$$LD_LIBRARY_PATH} $(PY) -m pytest -q -n 2 --durations=25 tests

# Every installed package at the lock's version (also run by each install above).
check-lock: $(STAMP)
	$(PY) tools/check_lock.py $(LOCK)

# Refresh the lock on purpose: resolve pyproject's ranges afresh in a throw-away venv.
lock:
	rm -rf .lock-venv
	$(PYTHON) -m venv .lock-venv
	.lock-venv/bin/python -m pip install -q --upgrade pip setuptools wheel
	.lock-venv/bin/python -m pip install -q -e ".[test,lammps]"
	.lock-venv/bin/python tools/freeze_lock.py $(LOCK)
	rm -rf .lock-venv

# The whole chain on the bundled examples: photos → AoR; one DEM AoR test; a small
# calibration campaign (screening → response surface → optimizer → verification).
demo: $(STAMP)
	$(DEMCAL) demo
	$(DEMCAL) repose examples/repose_quick.toml --out $(RUNS)/repose_quick
	@# exit 1 is a finished campaign whose verdict is not_verified: the demo still ran end to end
	$(DEMCAL) calibrate examples/campaign_demo.toml --out $(RUNS)/campaign_demo || [ $$? -eq 1 ]
	@echo "report: $(RUNS)/campaign_demo/report.html   heap: $(RUNS)/repose_quick/heap_side.png"

# Benchmarks print their figures and update benchmarks/RESULTS.md (quiet machine please).
bench: $(STAMP)
	$(PY) benchmarks/bench_aor.py
	$(PY) benchmarks/bench_repose.py --skip-paper
	$(PY) benchmarks/bench_campaign.py
	$(PY) benchmarks/bench_engine.py --skip-lammps

# The engine benchmark side by side with LAMMPS (optional extra: lammps + mpich from PyPI).
bench-lammps: $(LAMMPS_STAMP)
	$(PY) benchmarks/bench_engine.py

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache
