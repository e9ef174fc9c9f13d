"""Issue 26, a blown-up simulation is a result: exit 1, one line, no garbage outputs.

On the main branch of 18 Dec a blown-up ``simulate`` left ``trajectory.npz`` and ``vtk/``
(and SIGTERM a ``.trajectory.*`` folder), and ``repose`` printed a traceback.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
EX = Path(__file__).resolve().parents[1] / "examples"

SCENE = """
[simulation]
t_end = 1e-3
dt_rayleigh_fraction = 0.1
output_every = 1e-4
[[materials]]
name = "glass"
density = 2500.0
shear_modulus = 2.0e10
poisson = 0.25
[[interactions]]
pair = ["glass", "glass"]
restitution = 0.5
static_friction = 0.5
rolling_friction = 0.01
surface_energy = 0.0
[[particles]]
material = "glass"
radius = 1e-3
position = [0.0, 0.0, 0.0]
velocity = [0.0, 0.0, VELOCITY]
[[particles]]
material = "glass"
radius = 1e-3
position = [0.0, 0.0, 0.0025]
"""


def _env():
    return dict(os.environ, NUMBA_NUM_THREADS="1",
                PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _demcal(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "demcal", *map(str, args)],
                          capture_output=True, text=True, env=_env(), timeout=timeout)


def test_implausible_velocity_is_refused_without_force(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace("VELOCITY", "1e300"))
    res = _demcal("simulate", scene, "--out", tmp_path / "out", "--no-progress", timeout=120)
    assert res.returncode == 2, res.stderr
    assert "velocity (speed) = 1e+300 m/s is outside the plausible range" in res.stderr
    assert not (tmp_path / "out").exists()


def test_blown_up_run_is_exit_1_one_line_and_no_trajectory(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace("VELOCITY", "1e300"))
    out = tmp_path / "out"
    res = _demcal("simulate", scene, "--out", out, "--no-progress", "--force")
    assert res.returncode == 1, res.stderr
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1 and "Traceback" not in res.stderr, res.stderr
    assert "step 1" in errors[0] and "t = " in errors[0] and "particle 0" in errors[0]
    assert not (out / "trajectory.npz").exists() and not (out / "vtk").exists()
    assert not list(out.glob(".trajectory.*"))
    rec = json.loads((out / "result.json").read_text())
    assert rec["status"] == "blew_up" and rec["step"] == 1 and rec["particle"] == 0


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_leaves_no_temporary_trajectory(tmp_path, sig, code):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.replace("t_end = 1e-3", "t_end = 5.0")
                     .replace("output_every = 1e-4", "output_every = 1e-3")
                     .replace("VELOCITY", "0.0"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "demcal", "simulate", str(scene), "--out",
                             str(out), "--no-progress", "--force"], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.time() + 400
        while time.time() < deadline and not list(out.glob(".trajectory.*")):
            time.sleep(0.2)   # the run's spool folder exists: the run is under way
        assert list(out.glob(".trajectory.*")), "the run never started"
        time.sleep(1.0)
        proc.send_signal(sig)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == code, proc.stderr.read()[-2000:]
    assert b"Traceback" not in proc.stderr.read()
    assert not list(out.glob(".trajectory.*"))
    assert not list(out.glob(".*.tmp"))


def test_surface_energy_1e_300_is_zero():
    from demcal.config.base import validate
    from demcal.config.materials import InteractionProperties

    it = validate(InteractionProperties, {"restitution": 0.5, "static_friction": 0.5,
                                          "rolling_friction": 0.1, "surface_energy": 1e-300}, "t")
    assert it.surface_energy == 0.0


@pytest.mark.parametrize("exc, code", [
    (KeyboardInterrupt(), 130),
    (SystemError("CPUDispatcher(<function build_pairs>) returned a result with an exception "
                 "set"), None),
])
def test_interrupt_inside_a_kernel_is_exit_130(exc, code):
    from demcal.cli import error_line

    if code is None:   # numba's SystemError, raised while a KeyboardInterrupt is pending
        try:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as ki:
                raise exc from ki
        except SystemError as chained:
            exc, code = chained, 130
    assert error_line(exc)[0] == code
    assert error_line(SystemError("unrelated")) is None


def test_stale_spool_of_a_killed_run_is_removed(tmp_path):
    import numpy as np

    from demcal.dem.io import TrajectoryWriter

    stale = tmp_path / ".trajectory.abc123"
    stale.mkdir()
    (stale / "x.f64").write_bytes(b"\0" * 64)
    (tmp_path / ".trajectory.npz.xyz.tmp").write_bytes(b"junk")
    with TrajectoryWriter(tmp_path, np.ones(2) * 1e-3, vtu=False) as w:
        w.append(0.0, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trajectory.npz"]
