"""The AoR-test config: presets, layering, --set overrides, one-line errors."""

import math
import subprocess
import sys
from pathlib import Path

import pytest

from demcal.config.repose import (
    ReposeConfig,
    build_config,
    load_repose_config,
    parse_set,
    rayleigh_step_estimate,
)
from demcal.errors import InputError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_defaults_are_the_study_instrument():
    cfg = ReposeConfig()
    assert cfg.funnel.outlet_height == pytest.approx(0.150)
    assert cfg.disc.diameter == pytest.approx(0.150)
    assert cfg.particles.radius_mean == pytest.approx(1e-3)
    assert cfg.particles.radius_sd == pytest.approx(1e-4)
    assert cfg.particles.truncation_sd == 3.0
    assert cfg.run.dt_rayleigh_fraction == 0.1
    assert cfg.run.t_end == 3.0


def test_rayleigh_step_by_hand():
    # R_min = 1 mm - 3 * 0.1 mm = 0.7 mm, rho 1500, G 1e6, nu 0.3
    expect = math.pi * 0.7e-3 * math.sqrt(1500 / 1e6) / (0.1631 * 0.3 + 0.8766)
    assert rayleigh_step_estimate(build_config(preset="quick")) == pytest.approx(expect)
    assert expect == pytest.approx(9.2e-5, rel=0.01)


def test_layers_preset_file_set():
    cfg = build_config({"preset": "quick", "particles": {"count": 500}},
                       sets=["particle_particle.static_friction=0.9", "measurement.azimuths_deg=[0, 90]"])
    assert cfg.preset == "quick"
    assert cfg.disc.diameter == pytest.approx(0.04)          # from the preset
    assert cfg.particles.count == 500                        # file wins over preset
    assert cfg.particles.radius_mean == pytest.approx(1e-3)  # model default kept
    assert cfg.particle_particle.static_friction == 0.9      # --set wins
    assert cfg.particle_particle.surface_energy == 0.05
    assert cfg.measurement.azimuths_deg == [0.0, 90.0]


def test_cli_preset_wins_over_file():
    cfg = build_config({"preset": "quick"}, preset="paper")
    assert cfg.preset == "paper" and cfg.disc.diameter == pytest.approx(0.15)


def test_total_mass_replaces_count():
    cfg = build_config(preset="quick", sets=["particles.total_mass=0.002"])
    assert cfg.particles.count is None and cfg.particles.total_mass == 0.002


def test_parse_set_values():
    assert parse_set("a.b=0.5") == (["a", "b"], 0.5)
    assert parse_set("a=true") == (["a"], True)
    assert parse_set("funnel.stl=parts/f.stl") == (["funnel", "stl"], "parts/f.stl")


@pytest.mark.parametrize(
    "sets, fragment",
    [
        (["funnel.outlet_diameter=0.007"], "narrower than 4 particle diameters"),
        (["particles.count=0"], "zero particles"),
        (["particles.total_mass=0"], "zero particles"),
        (["particles.radius_sd=-1e-4"], "radius_sd must not be negative"),
        (["particles.colour=1"], "particles.colour: unknown key"),
        (["run.t_end=-1"], "run.t_end"),
        (["funnel.outlet_diameter=0.05"], "wider than top_diameter"),
        (["nonsense"], "expected key=value"),
    ],
)
def test_one_line_errors(sets, fragment):
    with pytest.raises(InputError) as info:
        build_config(preset="quick", sets=sets)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_preset():
    with pytest.raises(InputError, match="unknown preset 'fast'"):
        build_config(preset="fast")


def test_examples_load():
    q = load_repose_config(EXAMPLES / "repose_quick.toml")
    p = load_repose_config(EXAMPLES / "repose_paper.toml")
    assert q.preset == "quick" and p.preset == "paper"
    assert q == build_config(preset="quick", sets=["particles.seed=1"])
    assert p == build_config(preset="paper", sets=["particles.seed=1"])


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "demcal", "repose", *args], capture_output=True, text=True)


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--preset", "fast"], "unknown preset"),
        (["--set", "funnel.outlet_diameter=0.004"], "narrower than 4 particle diameters"),
        (["--set", "particles.count=0"], "zero particles"),
        (["--set", "particles.radius_sd=-0.0001"], "negative"),
    ],
)
def test_cli_bad_config_exit_2(tmp_path, extra, fragment):
    res = _cli(str(EXAMPLES / "repose_quick.toml"), "--out", str(tmp_path / "o"), *extra)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0]


def test_cli_missing_file(tmp_path):
    res = _cli(str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "no such file" in res.stderr


def test_cli_help():
    res = _cli("--help")
    assert res.returncode == 0 and "--preset" in res.stdout and "--set" in res.stdout


def test_relative_stl_path_is_relative_to_the_file(tmp_path):
    (tmp_path / "sub").mkdir()
    cfg_file = tmp_path / "sub" / "c.toml"
    cfg_file.write_text('preset = "quick"\n[disc]\ndiameter = 0.04\nstl = "disc.stl"\n')
    cfg = load_repose_config(cfg_file)
    assert cfg.disc.stl == str((tmp_path / "sub" / "disc.stl").resolve())
    assert cfg.funnel.stl is None


def test_sleep_is_off_in_every_preset_and_its_rule_comes_from_run():
    from demcal.dem.sleep import SleepRule
    from demcal.scenes.instrument.engine import sleep_rule

    for preset in ("quick", "mid", "paper"):
        assert sleep_rule(build_config(preset=preset).run) is None
    assert build_config(preset="paper").run.settled_hold_time == 0.02
    assert sleep_rule(build_config(preset="paper", sets=["run.sleep=true"]).run) == SleepRule()
    cfg = build_config(preset="quick", sets=["run.sleep=true", "run.sleep_speed=0.002",
                                              "run.wake_speed=0.005",
                                              "run.sleep_hold_time=0.01"])
    assert sleep_rule(cfg.run) == SleepRule(speed=0.002, hold_time=0.01, wake_speed=0.005)


def test_a_wake_speed_below_the_sleep_speed_is_a_clear_error():
    with pytest.raises(InputError, match="wake_speed"):
        build_config(preset="quick", sets=["run.sleep=true", "run.wake_speed=0.0005"])
