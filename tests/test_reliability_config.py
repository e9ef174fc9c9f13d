"""Issue 13, config models: finite numbers, no booleans for numbers, one-line file errors."""

import math

import pytest
from pydantic import Field

from demcal.config.base import StrictModel, load_toml, read_toml, validate
from demcal.config.repose import build_config, load_repose_config
from demcal.config.scene import scene_from_dict
from demcal.errors import InputError


class Table(StrictModel):
    a: float = Field(gt=0)
    n: int = 1
    v: tuple[float, float] = (0.0, 0.0)
    flag: bool = False


def _msg(fn, *args, **kw) -> str:
    with pytest.raises(InputError) as info:
        fn(*args, **kw)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_says_must_be_finite(value):
    msg = _msg(validate, Table, {"a": value}, "t.toml")
    assert msg.startswith("t.toml: a: must be finite")
    assert "greater than" not in msg


@pytest.mark.parametrize("data, key", [({"a": True}, "a:"), ({"a": 1, "n": False}, "n:"),
                                       ({"a": 1, "v": [1.0, True]}, "v:")])
def test_bool_is_not_a_number(data, key):
    msg = _msg(validate, Table, data, "t.toml")
    assert key in msg and "true/false" in msg


def test_bool_field_still_takes_bool():
    assert validate(Table, {"a": 1, "flag": True}, "t").flag is True


@pytest.mark.parametrize("key", ["material.density", "material.shear_modulus",
                                 "particles.feed_rate", "run.t_end"])
def test_repose_set_inf(key):
    msg = _msg(build_config, sets=[f"{key}=inf"])
    assert f"{key}: must be finite (got inf)" in msg


def test_repose_density_true():
    assert "material.density: expected a number, got true/false" in _msg(
        build_config, sets=["material.density=true"])


def test_repose_nan_not_greater_than():
    msg = _msg(build_config, sets=["material.density=nan"])
    assert "must be finite" in msg and "greater" not in msg


def _scene(**sim):
    return {"simulation": {"t_end": 0.1, **sim},
            "materials": [{"name": "m", "density": 1000.0, "shear_modulus": 1e6, "poisson": 0.3}],
            "interactions": [{"pair": ["m", "m"], "restitution": 0.5, "static_friction": 0.5,
                              "rolling_friction": 0.0}],
            "particles": [{"material": "m", "radius": 1e-3, "position": [0, 0, 0]}]}


def test_scene_density_true_and_inf():
    d = _scene()
    d["materials"][0]["density"] = True
    assert "materials.0.density: expected a number" in _msg(scene_from_dict, d)
    d = _scene(t_end=math.inf)
    assert "simulation.t_end: must be finite" in _msg(scene_from_dict, d)


def test_deeply_nested_toml(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text("a = " + "[" * 3000 + "]" * 3000 + "\n")
    assert "nested too deeply" in _msg(read_toml, p)


def test_deeply_nested_set_value():
    assert "nested too deeply" in _msg(build_config, sets=["run.t_end=" + "[" * 3000 + "]" * 3000])


def test_directory_and_missing_file(tmp_path):
    assert "is a directory" in _msg(load_toml, tmp_path, Table)
    assert "no such file" in _msg(load_toml, tmp_path / "nope.toml", Table)
    assert "is a directory" in _msg(load_repose_config, tmp_path)


def test_negative_seeds():
    assert "particles.seed" in _msg(build_config, sets=["particles.seed=-1"])
    d = _scene()
    d["lattices"] = [{"material": "m", "radius": 1e-3, "origin": [0, 0, 1], "counts": [1, 1, 1],
                      "seed": -1}]
    assert "lattices.0.seed" in _msg(scene_from_dict, d)


def test_end_to_end_exit_2_one_line(tmp_path):
    """The real entry point: stderr is one `error:` line, exit 2, nothing written."""
    import subprocess
    import sys
    from pathlib import Path

    quick = Path(__file__).resolve().parents[1] / "examples/repose_quick.toml"
    res = subprocess.run([sys.executable, "-m", "demcal", "repose", str(quick), "--out",
                          str(tmp_path / "o"), "--set", "material.density=inf"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: ")
    assert "material.density: must be finite (got inf)" in res.stderr
    assert not (tmp_path / "o").exists()
