"""Issue 13, resource guards: memory, steps, frames are estimated and refused before allocating."""

from pathlib import Path

import pytest

from demcal import resources
from demcal.errors import InputError
from reliability_helpers import user_error

EX = Path(__file__).resolve().parents[1] / "examples"
QUICK = EX / "repose_quick.toml"
BOUNCE = (EX / "scenes/bounce.toml").read_text()


def scene(tmp_path, text):
    p = tmp_path / "scene.toml"
    p.write_text(text)
    return p


def test_repose_billion_particles(tmp_path):
    msg = user_error("repose", QUICK, "--out", tmp_path / "o", "--set", "particles.count=1000000000")
    assert "1e+09 particles" in msg and "of memory, more than the limit" in msg
    assert not (tmp_path / "o").exists()


def test_repose_total_mass_estimated(tmp_path):
    msg = user_error("repose", QUICK, "--out", tmp_path / "o", "--set", "particles.total_mass=1e6")
    assert "particles" in msg and "more than the limit" in msg


def test_repose_output_every_below_dt(tmp_path):
    msg = user_error("repose", QUICK, "--out", tmp_path / "o", "--set", "run.output_every=1e-9")
    assert "run: output_every = 1e-09 s is below the time step" in msg


def test_scene_lattice_1000_cubed(tmp_path):
    text = BOUNCE + ('\n[[lattices]]\nmaterial = "rubber"\nradius = 0.001\norigin = [0, 0, 0.5]\n'
                     "counts = [1000, 1000, 1000]\n")
    msg = user_error("simulate", scene(tmp_path, text), "--out", tmp_path / "o")
    assert "1e+09 particles" in msg and "memory" in msg and "--force" in msg


@pytest.mark.parametrize("old, new, text", [
    ("dt_rayleigh_fraction = 0.1 ", "dt = 1e-300 ", "t_end / dt"),
    ("output_every = 0.005", "output_every = 1e-7", "output_every = 1e-07 s is below the time step"),
    ("output_every = 0.005", "output_every = 0.00012", "output frames"),
])
def test_scene_steps_and_frames(tmp_path, old, new, text):
    assert old in BOUNCE
    t = BOUNCE.replace(old, new).replace("t_end = 0.6", "t_end = 20.0")
    msg = user_error("simulate", scene(tmp_path, t), "--out", tmp_path / "o")
    assert text in msg and ("limit" in msg or "below" in msg)


def test_check_helpers_name_estimate_and_limit(monkeypatch):
    monkeypatch.setattr(resources, "available_memory", lambda: 2_000_000_000)
    with pytest.raises(InputError, match=r"needs about 3 GB of memory, more than the limit 1 GB"):
        resources.check_memory(3e9, "a thing")
    resources.check_memory(3e9, "a thing", force=True)
    with pytest.raises(InputError, match="would write about"):
        resources.check_disk(1e30, ".", "output")


def test_available_memory_is_positive():
    assert 0 < resources.available_memory()
