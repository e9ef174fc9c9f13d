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


def _mesh_floor(kind):
    from demcal.dem.walls import MeshWall

    h = 0.05
    if kind == "flat":      # two triangles, the diagonal through the origin
        v = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], float)
        f = np.array([[0, 1, 2], [0, 2, 3]])
    else:                   # a fan of 8 triangles around the origin (a shared vertex)
        ang = np.linspace(0, 2 * np.pi, 9)[:-1]
        v = np.vstack([[0, 0, 0], np.c_[h * np.cos(ang), h * np.sin(ang), np.zeros(8)]])
        f = np.array([[0, 1 + k, 1 + (k + 1) % 8] for k in range(8)])
    return MeshWall(v, f, "steel")


@pytest.mark.parametrize("kind, where", [("flat", (0.0, 0.0)), ("flat", (1e-9, 0.0)),
                                         ("flat", (3e-4, 0.0)), ("fan", (0.0, 0.0))])
def test_impact_on_a_triangle_mesh_equals_the_plane(kind, where):
    """On a shared edge or vertex of a flat mesh a sphere must feel one contact, not two."""
    def impact(walls):
        ps = ParticleSet(position=[[where[0], where[1], R + 1e-5]], radius=[R], material="rubber",
                         velocity=[[0, 0, -V]])
        ips = [InteractionPair(("rubber", "rubber"), 0.5, 0.3, 0.0),
               InteractionPair(("rubber", "steel"), 0.5, 0.3, 0.0)]
        _, t_c = hertz(MASS, R, e_star(RUBBER, STEEL), V)
        dt = t_c / 500
        sim = Simulation([RUBBER, STEEL], ips, ps, walls, dt=dt, gravity=(0, 0, 0))
        lowest = []
        sim.run(1.5 * t_c, check_every=dt, stop_when=lambda s: lowest.append(s._x[0, 2]) or False)
        return min(lowest), sim.velocities[0]

    z_plane, v_plane = impact([PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="steel")])
    z_mesh, v_mesh = impact([_mesh_floor(kind)])
    assert R - z_mesh == pytest.approx(R - z_plane, rel=1e-6)
    np.testing.assert_allclose(v_mesh, v_plane, atol=1e-9)
