"""Contact sub-model slots: registry and dispatch, EDEM JKR V2 against JKR theory, a
sub-model registered by a test, the ``[contact]`` table of scene files and repose configs."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import contact_submodel_linear_cohesion as linear_cohesion
from demcal.config.repose import build_config
from demcal.config.scene import build_simulation, scene_from_dict
from demcal.dem import slots
from demcal.dem.contact import jkr_cutoff
from demcal.dem.materials import InteractionPair, Material, effective_youngs_modulus
from demcal.dem.simulation import ParticleSet, Simulation
from demcal.dem.submodels.registry import REGISTRY
from demcal.errors import InputError

R = 1e-3
R_EFF = R / 2
GAMMA = 0.2
MAT = Material("m", 1200.0, 1e7, 0.3)
E_EFF = effective_youngs_modulus(MAT, MAT)


def jkr_force(delta: float) -> float:
    """Stable-branch JKR force at overlap δ, solved independently of the engine (brentq)."""
    a_min = (R_EFF**2 * math.pi * GAMMA / (4 * E_EFF)) ** (1 / 3)   # dδ/da = 0: curve's end

    def gap(a):
        return a * a / R_EFF - math.sqrt(4 * math.pi * GAMMA * a / E_EFF) - delta

    a = brentq(gap, a_min, 1e-2, xtol=1e-18, rtol=1e-15)
    return 4 * E_EFF * a**3 / (3 * R_EFF) - 4 * math.sqrt(math.pi * GAMMA * E_EFF) * a**1.5


def two_spheres(contact, *, registry=None, extra=()):
    """Two equal spheres on the z axis, elastic (e = 1), frictionless; gravity off."""
    pair = InteractionPair(("m", "m"), 1.0, 0.0, 0.0, GAMMA, extra=extra)
    parts = ParticleSet(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2 * R + 1e-5]]), np.full(2, R), "m")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulation([MAT], [pair], parts, dt=1e-7, gravity=(0, 0, 0), contact=contact,
                         registry=registry, skin=0.2 * R)
    sim.record_pair_forces = True      # normal_forces reads the pair's row
    return sim


def normal_forces(sim, deltas):
    """F_n (repulsive positive) of the pair at each overlap, one force evaluation each."""
    out = []
    with sim._threads(1):
        for d in deltas:
            sim._x[1] = (0.0, 0.0, 2 * R - d)
            sim._v[:] = 0.0
            sim._w[:] = 0.0
            sim._forces()
            out.append(-sim._pf[0, 2])
    return np.array(out)


# --------------------------------------------------------------------------- registry


def test_dispatch_file_is_written_from_the_registry():
    path = Path(slots.__file__).with_name("submodels") / "dispatch.py"
    assert path.read_text() == slots.dispatch_source(REGISTRY), \
        "run `python -m demcal.dem.slots` after changing the registry"


def test_defaults_and_the_lammps_preset():
    assert slots.contact_model() == slots.ContactModel(
        "jkr_edem_v1", "edem", "repulsive", "mindlin", "A")
    assert slots.contact_model(rolling_model="C").rolling == "C"
    lj = slots.contact_model("lammps_jkr")
    assert (lj.normal, lj.damping, lj.friction_limit, lj.tangential, lj.rolling) == (
        "jkr_lammps", "viscoelastic", "marshall", "mindlin_lammps", "sds")
    with pytest.raises(InputError, match="contradicts"):
        slots.contact_model("lammps_jkr", rolling_model="C")
    with pytest.raises(InputError, match="unknown normal model 'dmt'"):
        slots.ContactModel(normal="dmt").ids(REGISTRY)
    # every slot's history block is shared by its models; sds's spring does not flip
    flip = REGISTRY.history_flip(lj)
    o = REGISTRY.history_offset[("rolling", "sds")]
    assert list(flip[o:o + 3]) == [1.0, 1.0, 1.0]
    assert list(REGISTRY.history_flip(slots.ContactModel(rolling="C"))[o:o + 3]) == [-1.0] * 3


def test_missing_parameter_of_a_chosen_model_is_named():
    pair = InteractionPair(("m", "m"), None, 0.5, 0.1, 0.1)
    parts = ParticleSet(np.zeros((1, 3)), np.array([R]), "m")
    with pytest.raises(InputError, match="'viscoelastic' needs 'eta_n0'"):
        Simulation([MAT], [pair], parts, contact="lammps_jkr")


# --------------------------------------------------------------------------- JKR V2


def test_jkr_v2_jump_in_at_touch_and_persistence_to_the_cutoff():
    d_c = jkr_cutoff(R_EFF, E_EFF, GAMMA)              # < 0
    approach = np.linspace(1.5 * d_c, 0.5137 * abs(d_c), 301)   # no point on δ_c itself
    v2 = two_spheres(slots.ContactModel(normal="jkr_edem_v2"))
    f_app = normal_forces(v2, approach)
    # nothing before touch (V1 attracts there), then the JKR force at once
    apart = approach <= 0
    assert np.all(f_app[apart] == 0.0)
    v1 = two_spheres(slots.ContactModel())
    f_v1 = normal_forces(v1, approach)
    assert np.all(f_v1[apart & (approach > d_c)] < 0)
    first = np.flatnonzero(~apart)[0]
    assert f_app[first] == pytest.approx(jkr_force(approach[first]), rel=1e-9)
    # the jump: F(0+) = -(8/3)πγR* (a(0) = 4^{1/3} L)
    assert f_app[first] == pytest.approx(-8 / 3 * math.pi * GAMMA * R_EFF, rel=2e-2)
    assert np.allclose(f_app[~apart], [jkr_force(d) for d in approach[~apart]], rtol=1e-9)
    # retract: the stable branch down to δ_c, then nothing
    retract = approach[::-1]
    f_ret = normal_forces(v2, retract)
    held = retract >= d_c
    assert np.allclose(f_ret[held], [jkr_force(d) for d in retract[held]], rtol=1e-9)
    assert np.all(f_ret[held & (retract < 0)] < 0)
    assert np.all(f_ret[~held] == 0.0)
    # once broken, a new approach is force-free until the next touch
    again = normal_forces(v2, np.linspace(0.9 * d_c, -0.01 * abs(d_c), 20))
    assert np.all(again == 0.0)


def test_jkr_v2_hysteresis_loop_energy():
    """Area between approach and retract = -∫_{δ_c}^0 F_JKR dδ, in closed form.

    With a = Lα, δ = (L²/R*)(α² - 2√α), F = πγR*((4/3)α³ - 4α^{3/2}):
    ∫ F dδ = πγR* L²/R* [(8/15)α⁵ - (8/3)α^{7/2} + 2α²] between α_c and α(0) = 4^{1/3}.
    """
    ell = (math.pi * GAMMA * R_EFF**2 / E_EFF) ** (1 / 3)
    alpha_c = (4.5 * (0.75 - 1 / math.sqrt(2))) ** (1 / 3)

    def prim(al):
        return 8 / 15 * al**5 - 8 / 3 * al**3.5 + 2 * al**2

    loss = -math.pi * GAMMA * R_EFF * ell**2 / R_EFF * (prim(4 ** (1 / 3)) - prim(alpha_c))
    d_c = jkr_cutoff(R_EFF, E_EFF, GAMMA)
    assert loss > 0
    # the closed form against quadrature of the independent JKR curve
    assert -quad(jkr_force, d_c, 0.0, epsabs=0, epsrel=1e-12)[0] == pytest.approx(loss, rel=1e-8)
    # the engine's loop, by the trapezoid rule over 2000 steps each way
    path = np.linspace(1.2 * d_c, 0.5137 * abs(d_c), 2001)
    sim = two_spheres(slots.ContactModel(normal="jkr_edem_v2"))
    f_app = normal_forces(sim, path)
    f_ret = normal_forces(sim, path[::-1])[::-1]
    area = np.trapezoid(f_app - f_ret, path)
    h = path[1] - path[0]
    assert area == pytest.approx(loss, abs=2 * h * 3 * math.pi * GAMMA * R_EFF)
    assert area == pytest.approx(loss, rel=1e-2)
    # V1 has no loop at all
    v1 = two_spheres(slots.ContactModel())
    assert np.array_equal(normal_forces(v1, path), normal_forces(v1, path[::-1])[::-1])


# --------------------------------------------------------------------------- a new model


def test_a_registered_sub_model_runs_a_contact():
    """The fixture's file plus one registry line: the engine runs its law."""
    registry = REGISTRY.with_model(linear_cohesion.MODEL)
    k_c = 2e3                                           # J/m³
    sim = two_spheres(slots.ContactModel(normal="linear_cohesion"), registry=registry,
                      extra=(("cohesion_energy_density", k_c),))
    deltas = np.array([-1e-7, 2e-7, 1e-6, 4e-6])
    f = normal_forces(sim, deltas)
    hertz = 4 / 3 * E_EFF * math.sqrt(R_EFF) * np.clip(deltas, 0, None) ** 1.5
    expected = np.where(deltas > 0, hertz - k_c * math.pi * R_EFF * np.clip(deltas, 0, None), 0)
    assert np.allclose(f, expected, rtol=1e-12, atol=1e-18)
    # and a short free run: the pair touching at rest stays bound and finite
    sim._x[1] = (0.0, 0.0, 2 * R - 1e-6)
    sim._v[:] = 0.0
    sim.run(sim.time + 200 * sim.dt)
    assert np.all(np.isfinite(sim.positions))


# --------------------------------------------------------------------------- configs


def _scene(contact=None, **pair):
    d = {"simulation": {"t_end": 1e-4},
         "materials": [{"name": "m", "density": 1200.0, "shear_modulus": 1e7, "poisson": 0.3}],
         "interactions": [{"pair": ["m", "m"], "static_friction": 0.5, "rolling_friction": 0.1,
                           "surface_energy": 0.1, **pair}],
         "particles": [{"material": "m", "radius": R, "position": [0, 0, 0]}]}
    if contact is not None:
        d["contact"] = contact
    return d


LAMMPS_KEYS = dict(eta_n0=1e5, rolling_stiffness=10.0, rolling_damping_coefficient=0.0)


def test_scene_contact_table():
    sim = build_simulation(scene_from_dict(_scene({"preset": "lammps_jkr"}, **LAMMPS_KEYS)))
    assert sim.contact == slots.PRESETS["lammps_jkr"]
    sim = build_simulation(scene_from_dict(_scene({"normal": "jkr_edem_v2"}, restitution=0.5)))
    assert sim.contact.normal == "jkr_edem_v2" and sim.contact.damping == "edem"
    old = _scene(None, restitution=0.5)
    old["simulation"]["rolling_model"] = "C"
    assert build_simulation(scene_from_dict(old)).contact.rolling == "C"
    bad = [
        (_scene({"preset": "lammps_jkr"}, eta_n0=1e5), "missing key rolling_stiffness"),
        (_scene({"normal": "dmt"}, restitution=0.5), "unknown normal model 'dmt'"),
        (_scene({"presets": "x"}, restitution=0.5), "contact.presets: unknown key"),
        (_scene(None), "missing key restitution"),
    ]
    for data, words in bad:
        with pytest.raises(InputError, match=words):
            scene_from_dict(data)


def test_repose_config_contact_table():
    keys = {t: dict(LAMMPS_KEYS) for t in ("particle_particle", "particle_steel")}
    cfg = build_config({"contact": {"preset": "lammps_jkr"}, **keys}, preset="quick")
    assert cfg.contact_model() == slots.PRESETS["lammps_jkr"]
    materials, interactions = cfg.engine_materials()
    assert interactions[0].eta_n0 == 1e5 and interactions[1].materials == ("substrate", "steel")
    assert build_config({"run": {"rolling_model": "C"}}).contact_model().rolling == "C"
    with pytest.raises(InputError, match="particle_particle.eta_n0 is missing"):
        build_config({"contact": {"preset": "lammps_jkr"}})
    with pytest.raises(InputError, match="contradicts"):
        build_config({"contact": {"rolling": "sds"}, "run": {"rolling_model": "C"}, **keys})
