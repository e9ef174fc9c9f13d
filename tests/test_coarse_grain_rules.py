"""Coarse-graining's similarity rules (benchmarks/coarse_grain.py, measured by the scale
ladder and not kept in the package: docs/fidelity.md), checked by hand and against the Bond
number the scene reports, and the ladder's ``--set`` form of them."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from coarse_grain import (  # noqa: E402
    check_outlet,
    coarse_grain,
    coarse_sets,
    outlet_diameters,
    surface_energy_factor,
)
from fidelity_ladder import level_sets, parse_level  # noqa: E402

from demcal.config.repose import build_config  # noqa: E402
from demcal.errors import InputError  # noqa: E402
from demcal.scenes.repose import bond_number  # noqa: E402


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


def test_sets_reproduce_the_rules():
    items = ["particle_particle.surface_energy=0.05", "particles.seed=3"]
    fine = build_config({}, preset="paper", sets=items).model_dump(mode="json")
    for k, rule in ((2.0, "bond"), (2.5, "bulk")):
        via_sets = build_config({}, preset="paper", sets=items + coarse_sets(fine, k, rule))
        assert via_sets.model_dump(mode="json") == build_config(coarse_grain(fine, k, rule)).model_dump(mode="json")
    with pytest.raises(InputError, match="Beverloo"):
        coarse_sets(fine, 3.0)


def test_ladder_levels():
    assert parse_level("paper") == ("paper", None, "bond")
    assert parse_level("paper-cg2") == ("paper", 2.0, "bond")
    assert parse_level("paper-cg2.5-bulk") == ("paper", 2.5, "bulk")
    for bad in ("paper-x2", "paper-cg2-weak", "paper-cg2-bulk-x"):
        with pytest.raises(SystemExit):
            parse_level(bad)
    toml, sets = level_sets("paper-cg2-bulk", ["particle_particle.surface_energy=0.05"])
    assert toml.name == "repose_paper.toml"
    assert "particle_particle.surface_energy=0.1" in sets and "particles.radius_mean=0.002" in sets
