"""demcal's ``lammps_jkr`` against LAMMPS, force for force (runs when LAMMPS is installed).

The harness is ``benchmarks/cross_lammps/force_for_force.py`` (it also writes
``benchmarks/RESULTS.md``); here it runs with ``--json --no-write`` in its own process,
since LAMMPS needs the venv's MPI library on ``LD_LIBRARY_PATH`` at start-up.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "cross_lammps" / "force_for_force.py"

# runs when the lammps extra is installed; DEMCAL_REQUIRE_LAMMPS=1 (CI) makes a missing
# LAMMPS a failure instead of a skip
pytestmark = pytest.mark.skipif(importlib.util.find_spec("lammps") is None
                                and os.environ.get("DEMCAL_REQUIRE_LAMMPS") != "1",
                                reason="LAMMPS not installed (pip install lammps mpich)")


def test_lammps_jkr_matches_lammps_on_every_step():
    proc = subprocess.run([sys.executable, str(SCRIPT), "--json", "--no-write"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    rep = json.loads(proc.stdout)
    for kind, p in rep["paths"].items():
        assert p["in_contact_steps"] > 0.8 * p["steps"], kind
        for key in ("fn", "ft", "mr"):
            assert p[key]["passed"], (kind, key, p[key])
            assert p[key]["largest"] > 0, (kind, key)        # the quantity was exercised
    assert rep["passed"]
    # the comparison has the power to see another law: EDEM's friction limit and spring
    assert rep["control"]["ft"] > 1e-3 and rep["control"]["mr"] > 1e-3
