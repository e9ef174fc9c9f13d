"""Bond number Bo = 3πγR*/(m g): hand-computed values, the repose hook, the calibrate warning."""

import json

import pytest
from typer.testing import CliRunner

from demcal.dem.bond import COLUMN_BOND_NUMBER, bond_numbers, jkr_pull_off_force, sphere_weight
from demcal.errors import InputError

# Hand computation, R = 1 mm, ρ = 1200 kg/m³, g = 9.81 m/s²:
#   m g = 1200 · (4/3)π · 1e-9 · 9.81 = 5.02655e-6 kg · 9.81 = 4.93104e-5 N
#   γ = 0.89, two spheres: R* = 0.5 mm, F_c = 3π · 0.89 · 5e-4 = 4.19403e-3 N -> Bo = 85.054
#   the same γ against a wall: R* = 1 mm, F_c = 8.38805e-3 N -> Bo = 170.11
WEIGHT_1MM_1200 = 4.93104e-5
BO_PP_089 = 85.054


def test_weight_and_pull_off_by_hand():
    assert sphere_weight(1e-3, 1200.0) == pytest.approx(WEIGHT_1MM_1200, rel=1e-5)
    assert jkr_pull_off_force(0.89, 5e-4) == pytest.approx(4.19403e-3, rel=1e-5)


def test_bond_numbers_by_hand():
    bo = bond_numbers(1e-3, 1200.0, 0.89, 0.89)
    assert bo.particle_particle == pytest.approx(BO_PP_089, rel=1e-4)
    assert bo.particle_wall == pytest.approx(170.11, rel=1e-4)
    # the regime table: γ = 0.05 / 0.1 / 0.3 J/m² on these spheres
    for gamma, expected in ((0.05, 4.7783), (0.1, 9.5567), (0.3, 28.670)):
        assert bond_numbers(1e-3, 1200.0, gamma, 0.0).particle_particle == pytest.approx(
            expected, rel=1e-4)
    # Bo ∝ γ/(ρ R²): half the radius, four times the Bond number
    assert bond_numbers(0.5e-3, 1200.0, 0.89, 0.0).particle_particle == pytest.approx(
        4 * BO_PP_089, rel=1e-4)


def test_no_cohesion_and_bad_input():
    bo = bond_numbers(1e-3, 1500.0, 0.0, 0.0)
    assert bo.particle_particle == 0.0 and bo.particle_wall == 0.0 and bo.largest == 0.0
    with pytest.raises(InputError):
        bond_numbers(1e-3, 1500.0, -0.1, 0.0)
    with pytest.raises(InputError):
        bond_numbers(0.0, 1500.0, 0.1, 0.0)


def test_repose_bond_number_of_config():
    from demcal.config.repose import build_config
    from demcal.scenes.repose import bond_number

    cfg = build_config(preset="quick", sets=["particle_particle.surface_energy=0.89",
                                             "material.density=1200.0",
                                             "particle_steel.surface_energy=0.1"])
    bo = bond_number(cfg)
    assert bo["particle_particle"] == pytest.approx(BO_PP_089, rel=1e-4)
    # wall: 3π · 0.1 · 1e-3 / 4.93104e-5 = 19.113
    assert bo["particle_wall"] == pytest.approx(19.113, rel=1e-4)


def test_repose_result_and_table(tmp_path):
    from demcal.cli import app

    out = tmp_path / "run"
    res = CliRunner().invoke(app, [
        "repose", "examples/repose_quick.toml", "--out", str(out), "--set", "particles.count=20",
        "--set", "run.t_end=0.005", "--set", "run.output_every=0.005",
        "--set", "material.density=1200.0", "--set", "particle_particle.surface_energy=0.89"])
    assert res.exit_code == 0, res.output
    assert "Bond number" in res.output and "85.1 / 0" in res.output
    rec = json.loads((out / "result.json").read_text())
    assert rec["bond_number"]["particle_particle"] == pytest.approx(BO_PP_089, rel=1e-4)
    assert rec["bond_number"]["particle_wall"] == 0.0


CAMPAIGN = """
name = "bo"
[base]
preset = "quick"
set = ["material.density=1200.0"]
[target]
angle_deg = 40.0
[[factors]]
name = "surface_energy"
key = "particle_particle.surface_energy"
low = {low}
high = {high}
[[factors]]
name = "radius"
key = "particles.radius_mean"
low = 0.9e-3
high = 1.1e-3
[[factors]]
name = "mu_s"
key = "particle_particle.static_friction"
low = 0.2
high = 0.8
"""


def _campaign(tmp_path, low, high):
    p = tmp_path / "campaign.toml"
    p.write_text(CAMPAIGN.format(low=low, high=high))
    return p


def test_calibrate_bond_range_by_hand(tmp_path):
    from demcal.calibrate.bond import bond_number_lines, bond_number_range
    from demcal.config.campaign import load_campaign

    cfg, here = load_campaign(_campaign(tmp_path, 0.05, 0.89))
    rng = bond_number_range(cfg, here)
    # Bo ∝ γ/R²: smallest at γ = 0.05, R = 1.1 mm; largest at γ = 0.89, R = 0.9 mm
    lo = 4.7783 / 1.1**2     # 3.9490
    hi = BO_PP_089 / 0.9**2  # 105.00
    assert rng["particle_particle"] == pytest.approx((lo, hi), rel=1e-4)
    assert rng["particle_wall"] == (0.0, 0.0)
    lines = bond_number_lines(cfg, here)
    assert "3.95–105" in lines[0]
    assert len(lines) == 2 and "expect columns" in lines[1] and hi > COLUMN_BOND_NUMBER

    cfg, here = load_campaign(_campaign(tmp_path, 0.02, 0.1))
    lines = bond_number_lines(cfg, here)
    assert len(lines) == 1 and "expect columns" not in lines[0]


def test_calibrate_cli_warns_before_running(tmp_path, monkeypatch):
    import demcal.calibrate.campaign as campaign
    from demcal.config.campaign import load_campaign
    from demcal.cli import app
    from demcal.errors import SimulationError

    calls = []

    def no_dem(path, out, **kwargs):   # the warning must come before any DEM run
        cfg, here = load_campaign(path)
        kwargs["on_checked"](cfg, here)   # run_campaign calls it once its checks passed
        calls.append(path)
        raise SimulationError("stopped by the test before running")

    monkeypatch.setattr(campaign, "run_campaign", no_dem)
    res = CliRunner().invoke(app, ["calibrate", str(_campaign(tmp_path, 0.05, 0.89)),
                                   "--out", str(tmp_path / "out")])
    assert calls and res.exit_code == 1
    assert "particle-particle 3.95–105" in res.output
    assert "expect columns" in res.output


def test_pull_off_is_asked_of_the_normal_law():
    from demcal.config.repose import build_config
    from demcal.dem.bond import normal_law_pull_off
    from demcal.scenes.repose import bond_number

    # every JKR law of the registry: F_c = 3π · 0.3 · 5e-4 = 1.41372e-3 N; Hertz: none
    for name in ("jkr_edem_v1", "jkr_edem_v2", "jkr_lammps"):
        assert normal_law_pull_off(name, 0.3, 5e-4, 1.43e6) == pytest.approx(1.41372e-3, rel=1e-5)
    assert normal_law_pull_off("hertz", 0.3, 5e-4, 1.43e6) == 0.0
    sets = ["particle_particle.surface_energy=0.89", "material.density=1200.0"]
    law = [f"{t}.{k}={v}" for t in ("particle_particle", "particle_steel")
           for k, v in (("eta_n0", 1e7), ("rolling_stiffness", 1.0),
                        ("rolling_damping_coefficient", 1e-3))]
    lammps = build_config(preset="quick", sets=sets + ['contact.preset="lammps_jkr"', *law])
    assert bond_number(lammps)["particle_particle"] == pytest.approx(BO_PP_089, rel=1e-4)
    hertz = build_config(preset="quick", sets=sets + ['contact.normal="hertz"'])
    assert bond_number(hertz) == {"particle_particle": 0.0, "particle_wall": 0.0}
