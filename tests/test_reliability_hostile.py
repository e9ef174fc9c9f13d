"""Issue 26, hostile inputs and faults: write targets, parse limits, locales.

Each test here failed on the main branch of 18 Dec (a traceback, or exit 0 on nonsense).
"""

from __future__ import annotations

import errno
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from reliability_helpers import invoke, user_error

EX = Path(__file__).resolve().parents[1] / "examples"
SRC = Path(__file__).resolve().parents[1] / "src"


def _moisture_csv(tmp_path: Path) -> Path:
    p = tmp_path / "m.csv"
    p.write_text("moisture,aor_deg\n0.05,30\n0.10,33\n0.15,36.5\n0.20,40\n0.25,42\n")
    return p


def _main(monkeypatch, capsys, *args) -> tuple[int, str]:
    """``demcal ARGS`` through the real entry point :func:`demcal.cli.main` (in-process)."""
    from demcal.cli import main

    monkeypatch.setattr(sys, "argv", ["demcal", *map(str, args)])
    with pytest.raises(SystemExit) as info:
        main()
    code = info.value.code
    return (0 if code is None else int(code)), capsys.readouterr().err


# ------------------------------------------------------------------ write targets

def test_name_too_long_is_refused_before_work(tmp_path):
    data = _moisture_csv(tmp_path)
    msg = user_error("moisture", "fit", data, "--save", tmp_path / ("a" * 300 + ".json"))
    assert "more than the file system allows (255)" in msg


def test_fifo_as_output_is_refused_and_left_alone(tmp_path):
    data = _moisture_csv(tmp_path)
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    msg = user_error("moisture", "fit", data, "--save", fifo)
    assert "is a FIFO, not a regular file" in msg
    assert fifo.is_fifo()


def test_out_folder_that_is_a_fifo(tmp_path):
    fifo = tmp_path / "out"
    os.mkfifo(fifo)
    msg = user_error("simulate", EX / "scenes/bounce.toml", "--out", fifo)
    assert "is a FIFO, not a folder" in msg


def test_read_only_place_is_refused_before_work(tmp_path, monkeypatch):
    """A read-only file system (EROFS) is seen by ``statvfs`` before any work starts."""
    real = os.statvfs

    class RO:
        def __init__(self, st):
            self._st = st

        def __getattr__(self, name):
            if name == "f_flag":
                return self._st.f_flag | os.ST_RDONLY
            return getattr(self._st, name)

    monkeypatch.setattr(os, "statvfs", lambda p: RO(real(p)))
    out = tmp_path / "design.csv"
    msg = user_error("doe", "design", "pb", EX / "doe/factors.toml", "--out", out)
    assert "read-only file system" in msg
    assert not out.exists()


def test_full_disk_is_refused_before_work(tmp_path, monkeypatch):
    real = os.statvfs

    class Full:
        def __init__(self, st):
            self._st = st

        def __getattr__(self, name):
            return 0 if name == "f_bavail" else getattr(self._st, name)

    monkeypatch.setattr(os, "statvfs", lambda p: Full(real(p)))
    msg = user_error("moisture", "fit", _moisture_csv(tmp_path), "--save", tmp_path / "f.json")
    assert "no space left" in msg


@pytest.mark.parametrize("err", [
    OSError(errno.EROFS, "Read-only file system", "/x/design.csv"),
    OSError(errno.ENOSPC, "No space left on device", "/x/design.csv"),
    OSError(errno.ENAMETOOLONG, "File name too long", "/x/design.csv"),
    sqlite3.OperationalError("database or disk is full"),
    sqlite3.DatabaseError("file is not a database"),
])
def test_error_while_writing_is_one_line_exit_2(tmp_path, monkeypatch, capsys, err):
    """The disk fills (or the folder turns read-only) after the checks: main() says so."""
    import demcal.doe.tables as tables

    def fail(df, path):
        raise err

    monkeypatch.setattr(tables, "write_csv", fail)
    code, stderr = _main(monkeypatch, capsys, "doe", "design", "pb", EX / "doe/factors.toml",
                         "--out", tmp_path / "d.csv")
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    if isinstance(err, OSError):
        assert err.strerror in lines[0] and "/x/design.csv" in lines[0]
    else:
        assert str(err) in lines[0]


def test_refused_config_creates_nothing(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text((EX / "scenes/bounce.toml").read_text() + "\nno_such_key = 1\n")
    out = tmp_path / "new" / "out"
    user_error("simulate", scene, "--out", out)
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


# ------------------------------------------------------------------ depth and size

def test_deep_dotted_toml_key(tmp_path):
    scene = tmp_path / "deep.toml"
    scene.write_text("a" + ".a" * 4000 + " = 1\n" + (EX / "scenes/bounce.toml").read_text())
    msg = user_error("simulate", scene, "--out", tmp_path / "o")
    assert "nested too deeply" in msg and "more than the limit 64" in msg


def test_deep_toml_header(tmp_path):
    cfg = tmp_path / "deep.toml"
    cfg.write_text("[" + ".".join(["t"] * 3000) + "]\nx = 1\n")
    msg = user_error("repose", cfg, "--out", tmp_path / "o")
    assert "nested too deeply" in msg and "more than the limit 64" in msg


def test_deep_set_key(tmp_path):
    msg = user_error("repose", EX / "repose_quick.toml", "--out", tmp_path / "o",
                     "--set", ".".join(["k"] * 5000) + "=1")
    assert "nested too deeply" in msg and "more than the limit 64" in msg


def test_deep_set_value(tmp_path):
    msg = user_error("repose", EX / "repose_quick.toml", "--out", tmp_path / "o",
                     "--set", "measurement.azimuths_deg=" + "[" * 3000 + "]" * 3000)
    assert "nested too deeply" in msg and "more than the limit 64" in msg


@pytest.mark.parametrize("nest", ["[", '{"a":'])
def test_deep_json_model(tmp_path, nest):
    close = "]" if nest == "[" else "}"
    model = tmp_path / "m.json"
    model.write_text(nest * 5000 + "1" + close * 5000)
    msg = user_error("doe", "optimize", model, "--target", "40")
    assert "nested too deeply (5000 levels, more than the limit 64)" in msg


def test_deep_json_moisture_fit(tmp_path):
    fit = tmp_path / "fit.json"
    fit.write_text('{"kind": "demcal.moisture_fit", "fits": ' + "[" * 4000 + "]" * 4000 + "}")
    msg = user_error("moisture", "predict", fit, "--moisture", "0.1")
    assert "nested too deeply" in msg and "more than the limit 64" in msg


def test_coefficient_that_is_a_string(tmp_path):
    import json

    from demcal.doe.analysis import fit_response_surface
    from demcal.doe.tables import read_csv

    df = read_csv(EX / "doe/bbd_results.csv")
    res = fit_response_surface(df, "aor_deg",
                               ["pp_static_friction", "pp_rolling_friction", "surface_energy"])
    d = res.model.to_dict()
    d["coded_coefficients"][next(iter(d["coded_coefficients"]))] = "abc"
    path = tmp_path / "m.json"
    path.write_text(json.dumps(d))
    msg = user_error("doe", "optimize", path, "--target", "40")
    assert "expected a number" in msg


def test_json_fifo_is_refused(tmp_path):
    fifo = tmp_path / "m.json"
    os.mkfifo(fifo)
    msg = user_error("doe", "optimize", fifo, "--target", "40", within=10)
    assert "not a regular file" in msg or "not a" in msg


# ------------------------------------------------------------------ locale

def test_ascii_locale_falls_back_to_ascii(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONIOENCODING", "LC_ALL", "LANG")}
    env.update(LC_ALL="C", LANG="C", PYTHONCOERCECLOCALE="0", PYTHONUTF8="0",
               PYTHONPATH=str(SRC) + os.pathsep + env.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-m", "demcal", "moisture", "fit",
                          str(_moisture_csv(tmp_path))], capture_output=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr.decode(errors="replace")
    out = res.stdout.decode("ascii")   # pure ASCII
    assert "R^2" in out and "+/-" in out


def test_invoke_maps_like_main():
    code, out = invoke("--version")
    assert code == 0 and out.strip()


# ------------------------------------------------------------------ plausibility and counts

@pytest.fixture(scope="module")
def rsm_model(tmp_path_factory):
    p = tmp_path_factory.mktemp("rsm") / "m.json"
    code, out = invoke("doe", "analyze", "rsm", EX / "doe/bbd_results.csv", "--response",
                       "aor_deg", "--save-model", p, "--json")
    assert code == 0, out
    return p


@pytest.mark.parametrize("target", ["-10", "0", "90", "1e300"])
def test_optimize_angle_target_outside_0_90(rsm_model, target):
    msg = user_error("doe", "optimize", rsm_model, "--target", target)
    assert "an angle of repose lies in (0°, 90°)" in msg


def test_optimize_1e9_solutions(rsm_model):
    msg = user_error("doe", "optimize", rsm_model, "--target", "40", "-n", "1000000000",
                     within=10)
    assert "more than the limit" in msg


def test_steepest_1e9_steps(tmp_path):
    model = tmp_path / "pb.json"
    code, out = invoke("doe", "analyze", "screening", EX / "doe/pb_results.csv", "--response",
                       "aor_deg", "--save-model", model, "--json")
    assert code == 0, out
    msg = user_error("doe", "steepest", model, "--out", tmp_path / "p.csv", "--steps",
                     "1000000000", within=10)
    assert "more than the limit" in msg
    assert not (tmp_path / "p.csv").exists()


@pytest.mark.parametrize("alpha", ["2", "nan", "0", "-0.1", "1"])
def test_alpha_must_be_a_level(alpha):
    msg = user_error("doe", "analyze", "screening", EX / "doe/pb_results.csv", "--response",
                     "aor_deg", "--alpha", alpha)
    assert "significance level" in msg


def test_factor_box_past_plausible_range_needs_force(tmp_path):
    f = tmp_path / "f.toml"
    f.write_text('[[factors]]\nname = "mu"\nkey = "particle_particle.static_friction"\n'
                 "low = 0.2\nhigh = 1e300\n"
                 '[[factors]]\nname = "g"\nkey = "particle_particle.surface_energy"\n'
                 "low = 0.0\nhigh = 1.0\n")
    msg = user_error("doe", "design", "pb", f, "--out", tmp_path / "d.csv")
    assert "high of particle_particle.static_friction" in msg and "--force" in msg
    code, out = invoke("doe", "design", "pb", f, "--out", tmp_path / "d.csv", "--force")
    assert code == 0, out


@pytest.mark.parametrize("key, value", [
    ("steel.density", "1e300"), ("steel.shear_modulus", "1e-300"),
    ("material.density", "1e-300"), ("particle_particle.restitution", "1e-300"),
    ("particle_particle.static_friction", "1e300"), ("particle_steel.rolling_friction", "1e300"),
    ("run.t_end", "1e300"), ("run.t_end", "1e-300"), ("funnel.top_diameter", "1e6"),
])
def test_repose_implausible_values(tmp_path, key, value):
    msg = user_error("repose", EX / "repose_quick.toml", "--out", tmp_path / "o",
                     "--set", f"{key}={value}")
    assert "plausible range" in msg or "greater than" in msg
    assert not (tmp_path / "o").exists()


def test_repose_too_many_azimuths(tmp_path):
    az = "[" + ",".join(["1.0"] * 1000) + "]"
    msg = user_error("repose", EX / "repose_quick.toml", "--out", tmp_path / "o",
                     "--set", f"measurement.azimuths_deg={az}")
    assert "at most 180" in msg


def test_repose_instrument_memory_estimated_before_allocating(tmp_path):
    msg = user_error("repose", EX / "repose_quick.toml", "--out", tmp_path / "o",
                     "--set", "funnel.top_diameter=90", within=20)
    assert "neighbour grid" in msg and "of memory, more than the limit" in msg


def test_repose_tiny_pixel(tmp_path):
    msg = user_error("repose", EX / "repose_quick.toml", "--out", tmp_path / "o",
                     "--set", "measurement.pixel_mm=1e-6", within=20)
    assert "pixel" in msg


# ------------------------------------------------------------------ moisture

def test_moisture_same_column_twice(tmp_path):
    msg = user_error("moisture", "fit", _moisture_csv(tmp_path), "--aor-col", "moisture")
    assert "both the moisture and the AoR column" in msg


def test_moisture_two_moisture_columns(tmp_path):
    p = tmp_path / "two.csv"
    p.write_text("moisture,mc,aor_deg\n0.05,0.05,30\n0.1,0.1,33\n0.15,0.15,36\n")
    msg = user_error("moisture", "fit", p)
    assert "could both be the moisture column" in msg


@pytest.mark.parametrize("models", ["", ",", " , "])
def test_moisture_empty_model_list(tmp_path, models):
    msg = user_error("moisture", "fit", _moisture_csv(tmp_path), "--models", models)
    assert "give at least one" in msg


def test_moisture_predict_on_nan_parameters(tmp_path):
    import json

    fit = tmp_path / "fit.json"
    code, out = invoke("moisture", "fit", _moisture_csv(tmp_path), "--save", fit, "--json")
    assert code == 0, out
    d = json.loads(fit.read_text())
    d["fits"]["linear"]["params"]["a"] = float("nan")
    fit.write_text(json.dumps(d))   # json writes NaN as the bare word NaN
    msg = user_error("moisture", "predict", fit, "--moisture", "0.1")
    assert "not a finite number" in msg


# ------------------------------------------------------------------ command scene outputs

def test_garbage_vtu_fails_the_run_not_the_campaign(tmp_path):
    """meshio answers some garbage with ``sys.exit``; that is one failed run."""
    from demcal.errors import SimulationError
    from demcal.scenes.command import read_particles

    bad = tmp_path / "heap.vtu"
    bad.write_text("garbage")
    with pytest.raises(SimulationError, match="cannot read particle positions"):
        read_particles(bad)
