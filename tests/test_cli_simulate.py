"""``demcal simulate``: the example scene end to end, and bad scenes (one line, exit 2)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
BOUNCE = ROOT / "examples" / "scenes" / "bounce.toml"


def demcal(*args, cwd=None):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(
        [sys.executable, "-m", "demcal", *args], capture_output=True, text=True, env=env,
        cwd=cwd, timeout=600,
    )


def write_toml(path: Path, data: dict) -> Path:
    """Minimal TOML writer for the scene dicts of these tests (tables, arrays of tables)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines = []
    for key, table in data.items():
        rows = table if isinstance(table, list) else [table]
        for row in rows:
            lines.append(f"[[{key}]]" if isinstance(table, list) else f"[{key}]")
            lines += [f"{k} = {value(v)}" for k, v in row.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def bounce_scene() -> dict:
    with BOUNCE.open("rb") as fh:
        return tomllib.load(fh)


def test_bounce_example_runs_and_rebounds_with_e_squared_height(tmp_path):
    out = tmp_path / "out"
    proc = demcal("simulate", str(BOUNCE), "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    printed = json.loads(proc.stdout)
    saved = json.loads((out / "result.json").read_text())
    assert printed == saved
    assert saved["stopped_because"] == "t_end" and saved["n_particles"] == 1
    assert saved["simulated_time_s"] == pytest.approx(0.6, abs=2 * saved["dt"])
    assert saved["steps"] > 1000

    scene = bounce_scene()
    traj = np.load(out / "trajectory.npz")
    t, z = traj["t"], traj["x"][:, 0, 2]
    assert traj["x"].shape == (len(t), 1, 3)
    # Frames every output_every (rounded to whole steps); the last one is at t_end.
    np.testing.assert_allclose(np.diff(t)[:-1], scene["simulation"]["output_every"], rtol=0.05)
    # Free fall from h = 0.1 m (the ball's bottom above the floor) and a rebound with
    # restitution e: the next apex is e² h above the floor (gravity acting during the ~7 ms
    # contact and the 5 ms sampling of the apex cost about 2 %).
    r = scene["particles"][0]["radius"]
    h = scene["particles"][0]["position"][2] - r
    e = scene["interactions"][1]["restitution"]
    g = 9.81
    t_impact = math.sqrt(2 * h / g)
    t_apex = t_impact + e * math.sqrt(2 * g * h) / g
    window = (t > t_impact + 0.02) & (t < 2 * t_apex - t_impact - 0.02)
    assert (z[window] - r).max() == pytest.approx(e**2 * h, rel=0.03)
    # Early frames: free fall z = z0 - g t²/2.
    early = t < 0.9 * t_impact
    np.testing.assert_allclose(z[early], h + r - 0.5 * g * t[early] ** 2, atol=2e-5)
    assert (z - r).min() > -0.05 * r  # never deep into the floor

    pvd = ET.parse(out / "vtk" / "particles.pvd").getroot()
    files = [d.get("file") for d in pvd.findall("./Collection/DataSet")]
    assert len(files) == len(t)
    assert all((out / "vtk" / f).is_file() for f in files)


def test_simulate_help():
    proc = demcal("simulate", "--help")
    assert proc.returncode == 0
    assert "--out" in proc.stdout and "--json" in proc.stdout


def _bad(tmp_path, mutate):
    data = bounce_scene()
    mutate(data)
    return write_toml(tmp_path / "bad.toml", data)


BAD_SCENES = {
    "unknown key": (lambda d: d["particles"][0].update(colour="red"),
                    ["particles.0.colour", "unknown key"]),
    "missing pair": (lambda d: d["interactions"].pop(1), ["missing pair rubber-steel"]),
    "negative radius": (lambda d: d["particles"][0].update(radius=-0.01),
                        ["particles.0.radius"]),
    "unknown material": (lambda d: d["walls"][0].update(material="stell"),
                         ["walls.0.material", "unknown material 'stell'"]),
    "dt above Rayleigh": (lambda d: (d["simulation"].pop("dt_rayleigh_fraction"),
                                     d["simulation"].update(dt=2e-3)),
                          ["simulation.dt", "Rayleigh"]),
    "overlapping fixed": (lambda d: d["particles"].extend([
        dict(material="rubber", radius=0.01, position=[0.1, 0.0, 0.05], fixed=True),
        dict(material="rubber", radius=0.01, position=[0.115, 0.0, 0.05], fixed=True)]),
        ["particles.1 and particles.2", "overlap"]),
    "bad wall": (lambda d: d["walls"][0].update(normal=[0.0, 0.0, 0.0]),
                 ["walls.0", "zero vector"]),
    "bad wall type": (lambda d: d["walls"][0].update(type="torus"), ["walls.0", "torus"]),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_bad_scene_one_line_exit_2(tmp_path, case):
    mutate, words = BAD_SCENES[case]
    path = _bad(tmp_path, mutate)
    proc = demcal("simulate", str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()  # nothing is written for a bad scene


def test_missing_scene_file(tmp_path):
    proc = demcal("simulate", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("error: ") and "no such file" in proc.stderr


def test_blow_up_is_one_line_exit_1(tmp_path):
    # 2 km/s into the floor: far beyond what the time step resolves; the guard stops the run.
    path = _bad(tmp_path, lambda d: d["particles"][0].update(velocity=[0.0, 0.0, -2000.0]))
    proc = demcal("simulate", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("error: ") and "time step" in lines[-1]
    assert all(ln.startswith(("error: ", "warning: ")) for ln in lines), proc.stderr
    assert "Traceback" not in proc.stderr
