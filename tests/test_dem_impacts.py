"""Normal and oblique impacts against Hertz theory and the restitution law (DESIGN §3)."""

import math

import numpy as np
import pytest

from demcal.dem.materials import InteractionPair, Material
from demcal.dem.simulation import ParticleSet, Simulation
from demcal.dem.walls import PlaneWall

RUBBER = Material("rubber", density=2000.0, shear_modulus=1.0e7, poisson=0.3)
STEEL = Material("steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)
R = 5e-3
V = 1.0
MASS = 4 / 3 * math.pi * R**3 * RUBBER.density


def e_star(a, b):
    ea = 2 * a.shear_modulus * (1 + a.poisson)
    eb = 2 * b.shear_modulus * (1 + b.poisson)
    return 1 / ((1 - a.poisson**2) / ea + (1 - b.poisson**2) / eb)


def hertz(m_eff, r_eff, e_eff, v):
    d_max = (15 * m_eff * v**2 / (16 * e_eff * math.sqrt(r_eff))) ** 0.4
    t_c = 2.868 * (m_eff**2 / (r_eff * e_eff**2 * v)) ** 0.2
    return d_max, t_c


def run_impact(kind, e, *, mu=0.0, vt=0.0, dt=None):
    """Head-on (or oblique, with ``vt``) impact; returns (sim, overlaps, times)."""
    ip_pp = InteractionPair(("rubber", "rubber"), e, mu, 0.0)
    ip_pw = InteractionPair(("rubber", "steel"), e, mu, 0.0)
    gap = 1e-5
    if kind == "binary":
        ps = ParticleSet(position=[[0, 0, 0], [2 * R + gap, 0, 0]], radius=[R, R], material="rubber",
                         velocity=[[V / 2, vt / 2, 0], [-V / 2, -vt / 2, 0]])
        walls = []
        overlap = lambda s: 2 * R - np.linalg.norm(s._x[1] - s._x[0])
        _, t_c = hertz(MASS / 2, R / 2, e_star(RUBBER, RUBBER), V)
    else:
        ps = ParticleSet(position=[[0, 0, R + gap]], radius=[R], material="rubber",
                         velocity=[[vt, 0, -V]])
        walls = [PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="steel")]
        overlap = lambda s: R - s._x[0, 2]
        _, t_c = hertz(MASS, R, e_star(RUBBER, STEEL), V)
    dt = dt or t_c / 1937.3     # not a divisor of t_c: the duration is measured, not given
    sim = Simulation([RUBBER, STEEL], [ip_pp, ip_pw], ps, walls, dt=dt, gravity=(0, 0, 0))
    deltas = []
    sim.run(1.5 * t_c + 2 * gap / V, check_every=dt,
            stop_when=lambda s: deltas.append(overlap(s)) or False)
    return sim, np.array(deltas), dt


def contact_duration(deltas, dt):
    """Time between the overlap's zero crossings, linearly interpolated between steps."""
    inside = np.flatnonzero(deltas > 0)
    k0, k1 = inside[0], inside[-1]
    t_in = (k0 - 1) + (-deltas[k0 - 1]) / (deltas[k0] - deltas[k0 - 1])
    t_out = k1 + deltas[k1] / (deltas[k1] - deltas[k1 + 1])
    return (t_out - t_in) * dt


@pytest.mark.parametrize("kind", ["binary", "wall"])
def test_hertz_elastic_impact(kind):
    sim, deltas, dt = run_impact(kind, 1.0)
    if kind == "binary":
        d_max, t_c = hertz(MASS / 2, R / 2, e_star(RUBBER, RUBBER), V)
        speed = np.linalg.norm(sim.velocities[1] - sim.velocities[0])
    else:
        d_max, t_c = hertz(MASS, R, e_star(RUBBER, STEEL), V)
        speed = sim.velocities[0, 2]
    assert deltas.max() == pytest.approx(d_max, rel=0.01)
    duration = contact_duration(deltas, dt)
    assert duration == pytest.approx(t_c, rel=0.01)
    assert speed == pytest.approx(V, rel=0.005)        # rebound speed = impact speed
    # and much tighter than the issue asks, as a regression guard on the integrator
    assert deltas.max() == pytest.approx(d_max, rel=1e-3)
    assert duration == pytest.approx(t_c, rel=1e-3)


@pytest.mark.parametrize("e", [0.2, 0.5, 0.8])
@pytest.mark.parametrize("kind", ["binary", "wall"])
def test_restitution(kind, e):
    sim, _, _ = run_impact(kind, e)
    if kind == "binary":
        rebound = np.linalg.norm(sim.velocities[1] - sim.velocities[0])
    else:
        rebound = sim.velocities[0, 2]
    assert rebound == pytest.approx(e * V, rel=0.01)


def test_oblique_sliding_impact_on_wall():
    """Gross sliding through the whole contact (e = 1): the Coulomb impulse is μ∫F_n dt = 2μ m v_n.

    Tangential speed drops by 2μ v_n and the spin grows by 5μ v_n/R (I = 2/5 m R²).
    """
    mu, vt = 0.1, 3.0
    sim, _, _ = run_impact("wall", 1.0, mu=mu, vt=vt)
    v = sim.velocities[0]
    w = sim.angular_velocities[0]
    assert v[2] == pytest.approx(V, rel=0.005)
    assert v[0] == pytest.approx(vt - 2 * mu * V, rel=0.01 * (2 * mu * V) / vt)
    assert w[1] == pytest.approx(5 * mu * V / R, rel=0.01)     # spin about +y: rolling along +x
