"""Coarse-graining (demcal.config.coarse): the similarity rules, checked by hand and against
the Bond number the scene reports."""

from __future__ import annotations

import math

import pytest

from demcal.config.coarse import (
    check_outlet,
    coarse_grain,
    outlet_diameters,
    surface_energy_factor,
)
from demcal.config.fidelity import FidelityLevel
from demcal.config.repose import build_config
from demcal.errors import InputError
from demcal.scenes.repose import bond_number


def paper(**sets) -> dict:
    items = [f"{k}={v}" for k, v in sets.items()]
    return build_config({}, preset="paper", sets=items).model_dump(mode="json")


def test_rules_by_hand():
    fine = paper(**{"particle_particle.surface_energy": 0.05, "particle_steel.surface_energy": 0.01})
    c = coarse_grain(fine, 2.0)
    p, q = fine["particles"], c["particles"]
    assert q["radius_mean"] == pytest.approx(2 * p["radius_mean"], rel=1e-15)
    assert q["radius_sd"] == pytest.approx(2 * p["radius_sd"], rel=1e-15)
    assert q["count"] == 7500                      # 60 000 / 8
    assert q["feed_rate"] == pytest.approx(30000 / 8)
    assert c["particle_particle"]["surface_energy"] == pytest.approx(0.2)    # × k²
    assert c["particle_steel"]["surface_energy"] == pytest.approx(0.04)
    assert c["run"]["settled_kinetic_energy"] == pytest.approx(8 * fine["run"]["settled_kinetic_energy"])
    # what is not particle-scale stays: instrument, material, friction, step fraction
    for table in ("funnel", "disc", "material", "steel", "measurement"):
        assert c[table] == fine[table]
    for key in ("static_friction", "rolling_friction", "restitution"):
        assert c["particle_particle"][key] == fine["particle_particle"][key]
    assert c["run"]["dt_rayleigh_fraction"] == fine["run"]["dt_rayleigh_fraction"]
    assert fine["particles"]["radius_mean"] == pytest.approx(1e-3)     # input untouched
    # the count is rounded up, never to nothing
    assert coarse_grain({"particles": {"count": 10, "radius_mean": 1e-3}}, 3.0)["particles"]["count"] == 1
    assert coarse_grain({"particles": {"count": 100, "radius_mean": 1e-3}}, 3.0)["particles"]["count"] == 4


def test_bond_rule_keeps_the_bond_number_and_bulk_rule_the_strength():
    fine = paper(**{"particle_particle.surface_energy": 0.05, "particle_steel.surface_energy": 0.02})
    bo = bond_number(build_config(fine))
    for k in (1.5, 2.0, 2.5):
        bond = bond_number(build_config(coarse_grain(fine, k, "bond")))
        bulk = bond_number(build_config(coarse_grain(fine, k, "bulk")))
        for key in ("particle_particle", "particle_wall"):
            assert bond[key] == pytest.approx(bo[key], rel=1e-9)
            # pull-off ∝ γR: ×k² under the bulk rule, the weight ×k³, so Bo / k
            assert bulk[key] == pytest.approx(bo[key] / k, rel=1e-9)
    assert surface_energy_factor(3.0, "bond") == 9.0 and surface_energy_factor(3.0, "bulk") == 3.0


def test_identity_and_bad_factors():
    fine = paper()
    assert coarse_grain(fine, 1.0) == fine
    for bad in (0.5, 0.0, -2, math.nan, math.inf, "two"):
        with pytest.raises(InputError, match="coarse_grain"):
            coarse_grain(fine, bad)
    with pytest.raises(InputError, match="cohesion_rule"):
        coarse_grain(fine, 2.0, "weak")


def test_outlet_check():
    fine = paper()
    # paper: 40 mm outlet, largest sphere 2.6 mm across → 15.4 diameters
    assert outlet_diameters(fine) == pytest.approx(0.04 / 2.6e-3)
    check_outlet(coarse_grain(fine, 2.5))          # 6.2 diameters: flows
    with pytest.raises(InputError, match="Beverloo"):
        check_outlet(coarse_grain(fine, 3.0))      # 5.1: arches
    assert outlet_diameters({"particles": {"radius_mean": 1e-3}}) is None


def test_fidelity_level_keys():
    lv = FidelityLevel(name="coarse", preset="paper", coarse_grain=2)
    assert lv.coarse_grain == 2.0 and lv.cohesion_rule == "bond"
    for bad in ({"coarse_grain": 0.5}, {"coarse_grain": float("nan")}, {"cohesion_rule": "x"}):
        with pytest.raises(ValueError):
            FidelityLevel(name="c", **bad)


def test_level_config_applies_the_rules():
    from demcal.calibrate.multifidelity_strategy import level_config

    fine = paper(**{"particle_particle.surface_energy": 0.1})
    assert level_config(fine, FidelityLevel(name="paper", preset="paper")) is fine
    c = level_config(fine, FidelityLevel(name="cg", preset="paper", coarse_grain=2, cohesion_rule="bulk"))
    assert c["particles"]["radius_mean"] == pytest.approx(2e-3)
    assert c["particle_particle"]["surface_energy"] == pytest.approx(0.2)
    with pytest.raises(InputError, match="Beverloo"):
        level_config(fine, FidelityLevel(name="cg", preset="paper", coarse_grain=3))


def test_cli_refuses_bad_factor(tmp_path, capsys, monkeypatch):
    from cli_helpers import run

    for k, msg in (("0.5", "expected a number"), ("3", "Beverloo")):
        code, out, err = run(["repose", "examples/repose_paper.toml", "--out", tmp_path / k,
                              "--coarse-grain", k], capsys, monkeypatch)
        assert code != 0
        assert msg in err
        assert "Traceback" not in out + err
