"""The test environment is the lock file's: every installed package at its locked version."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from check_lock import mismatches, read_lock  # noqa: E402

LOCK = ROOT / "requirements.lock"
IN_PROJECT_VENV = Path(sys.prefix).resolve() == (ROOT / ".venv").resolve()


@pytest.mark.skipif(not IN_PROJECT_VENV, reason="runs in the project's own .venv (make test)")
def test_every_installed_package_has_the_locked_version():
    assert mismatches(read_lock(LOCK)) == []


def test_the_lock_pins_every_dependency_exactly():
    pins = read_lock(LOCK)
    for name in ["numpy", "scipy", "numba", "pytest", "hypothesis", "lammps", "mpich", "pip"]:
        assert name in pins, name
    assert all(v and not v.startswith(("<", ">", "~", "!")) for v in pins.values())


def test_a_version_off_the_lock_is_reported(tmp_path):
    lock = read_lock(LOCK)
    lock["numpy"] = "0.0.1"
    del lock["scipy"]
    bad = mismatches(lock)
    assert any(b.startswith("numpy ") and "the lock says 0.0.1" in b for b in bad)
    assert any(b.startswith("scipy ") and "not in the lock" in b for b in bad)
    p = tmp_path / "l.txt"
    p.write_text("\n".join(f"{k}=={v}" for k, v in lock.items()))
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "check_lock.py"), str(p)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "differ from" in r.stderr
