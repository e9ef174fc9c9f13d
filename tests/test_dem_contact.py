"""JKR / Hertz normal contact against the analytic JKR curve (DESIGN §3).

The analytic side here is independent of the kernel: the stable-branch contact radius is
found by bracketing root search (scipy brentq) on δ = a²/R* - √(4πγa/E*), not by the
closed form the kernel uses.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from demcal.dem.contact import jkr_cutoff, jkr_reduced_radius, normal_jkr
from demcal.dem.materials import InteractionPair, Material, effective_youngs_modulus
from demcal.dem.simulation import ParticleSet, Simulation
from demcal.dem.walls import PlaneWall


def jkr_radius_exact(delta, r, e, gamma):
    """Stable-branch a(δ) by bracketing on δ(a) (a above the curve's turning point)."""
    a_turn = (math.pi * gamma * r * r / (4 * e)) ** (1 / 3)   # dδ/da = 0
    g = lambda a: a * a / r - math.sqrt(4 * math.pi * gamma * a / e) - delta
    hi = max(4 * a_turn, 2 * math.sqrt(r * abs(delta)) + 4 * a_turn)
    return brentq(g, a_turn, hi, xtol=1e-30, rtol=1e-15)


def jkr_force_exact(a, r, e, gamma):
    return 4 * e * a**3 / (3 * r) - 4 * math.sqrt(math.pi * gamma * e) * a**1.5


def cutoff_exact(r, e, gamma):
    a_c = (9 * math.pi * gamma * r * r / (2 * e) * (0.75 - 1 / math.sqrt(2))) ** (1 / 3)
    return a_c * a_c / r - math.sqrt(4 * math.pi * gamma * a_c / e)


R_EFF, E_EFF, GAMMA = 2.5e-3, 1.4e7, 0.8


def test_reduced_radius_matches_root_search():
    # universal curve Δ = α² - 2√α, over the whole stable branch incl. very deep overlap
    for big in np.concatenate([np.linspace(-1.186, 5.0, 400), np.logspace(0.5, 10, 60)]):
        alpha = jkr_reduced_radius(big)
        exact = brentq(lambda a: a * a - 2 * math.sqrt(a) - big, 4 ** (-1 / 3), 2 * math.sqrt(abs(big)) + 4,
                       xtol=1e-15, rtol=1e-15)
        assert alpha == pytest.approx(exact, rel=1e-12)


def test_normal_jkr_follows_the_curve():
    d_c = cutoff_exact(R_EFF, E_EFF, GAMMA)
    assert jkr_cutoff(R_EFF, E_EFF, GAMMA) == pytest.approx(d_c, rel=1e-12)
    for delta in np.linspace(d_c * 0.999, -20 * d_c, 200):
        a, f, f_rep = normal_jkr(delta, R_EFF, E_EFF, GAMMA)
        a_ex = jkr_radius_exact(delta, R_EFF, E_EFF, GAMMA)
        assert a == pytest.approx(a_ex, rel=1e-10)
        assert f == pytest.approx(jkr_force_exact(a_ex, R_EFF, E_EFF, GAMMA), rel=1e-8,
                                  abs=1e-10 * 3 * math.pi * GAMMA * R_EFF)
        assert f_rep == pytest.approx(4 * E_EFF * a_ex**3 / (3 * R_EFF), rel=1e-9)
    assert normal_jkr(d_c * 1.001, R_EFF, E_EFF, GAMMA) == (0.0, 0.0, 0.0)


def test_hertz_when_no_surface_energy():
    for delta in (1e-7, 1e-5, 1e-4):
        a, f, f_rep = normal_jkr(delta, R_EFF, E_EFF, 0.0)
        assert a == pytest.approx(math.sqrt(R_EFF * delta), rel=1e-14)
        assert f == pytest.approx(4 / 3 * E_EFF * math.sqrt(R_EFF) * delta**1.5, rel=1e-13)
        assert f_rep == f
    assert normal_jkr(-1e-9, R_EFF, E_EFF, 0.0) == (0.0, 0.0, 0.0)
    assert jkr_cutoff(R_EFF, E_EFF, 0.0) == 0.0


# --------------------------------------------------------------- through the Simulation
SOIL = Material("soil", density=1500.0, shear_modulus=1.0e7, poisson=0.3)
STEEL = Material("steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)


def _pair_sim(gamma, radius=2e-3, against="sphere"):
    ip = InteractionPair(("soil", "soil"), restitution=0.5, static_friction=0.5,
                         rolling_friction=0.1, surface_energy=gamma)
    if against == "plane":     # a steel plane x = 0 facing +x, the sphere on its +x side
        ipw = InteractionPair(("soil", "steel"), 0.5, 0.5, 0.1, surface_energy=gamma)
        ps = ParticleSet(position=[[1.0, 0, 0], [radius + 1e-3, 0, 0]], radius=[radius, radius],
                         material="soil", fixed=[True, False])
        return Simulation([SOIL, STEEL], [ip, ipw], ps,
                          [PlaneWall(point=(0, 0, 0), normal=(1, 0, 0), material="steel")],
                          gravity=(0, 0, 0))
    ps = ParticleSet(position=[[0, 0, 0], [2 * radius + 1e-3, 0, 0]], radius=[radius, radius],
                     material="soil", fixed=[True, False])
    return Simulation([SOIL], [ip], ps, gravity=(0, 0, 0))


def _force_on_second(sim, delta):
    r = sim._radius
    if sim._wa.kind.size:      # against the plane x = 0 (particle 0 is parked 1 m in front)
        sim._x[1] = (r[1] - delta, 0.0, 0.0)
    else:
        sim._x[1] = (r[0] + r[1] - delta, 0.0, 0.0)
    sim._rebuild()
    sim._forces(first=True)
    return sim._acc[1, 0] * sim._mass[1]      # +x: away from the other body, repulsive


@pytest.fixture
def one_thread():
    """Many tiny kernel calls: one thread (a parallel start costs more than the work)."""
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(old)


@pytest.mark.parametrize("against", ["sphere", "plane"])
def test_quasi_static_jkr_curve_approach_and_separation(against, one_thread):
    gamma, radius = 0.5, 2e-3
    sim = _pair_sim(gamma, radius, against)
    if against == "plane":     # R* = R, E* with the wall's material
        r_eff = radius
        e_eff = effective_youngs_modulus(SOIL, STEEL)
    else:
        r_eff = radius / 2
        e_eff = effective_youngs_modulus(SOIL, SOIL)
    d_c = cutoff_exact(r_eff, e_eff, gamma)
    f_max = 3 * math.pi * gamma * r_eff
    deltas = np.linspace(1.6 * d_c, -12 * d_c, 700)
    approach = np.array([_force_on_second(sim, d) for d in deltas])
    separation = np.array([_force_on_second(sim, d) for d in deltas[::-1]])[::-1]
    # not hysteretic: the same curve both ways
    np.testing.assert_array_equal(approach, separation)
    inside = deltas >= d_c
    assert np.all(approach[~inside] == 0.0)                     # zero below δ_c
    expected = np.array([jkr_force_exact(jkr_radius_exact(d, r_eff, e_eff, gamma), r_eff, e_eff, gamma)
                         for d in deltas[inside]])
    np.testing.assert_allclose(approach[inside], expected, rtol=1e-7, atol=1e-9 * f_max)
    # the force jumps from 0 to a tension just above the cut-off
    assert _force_on_second(sim, d_c * 0.9999) < -0.5 * f_max
    assert _force_on_second(sim, d_c * 1.0001) == 0.0
    # largest tension along the curve: 3πγR*
    assert approach.min() == pytest.approx(-f_max, rel=1e-4)
    # zero-load contact radius a0 = (9πγR*²/E*)^{1/3}: F(δ0) = 0 at δ0 = a0²/R* - √(4πγa0/E*)
    a0 = (9 * math.pi * gamma * r_eff**2 / e_eff) ** (1 / 3)
    d0 = a0**2 / r_eff - math.sqrt(4 * math.pi * gamma * a0 / e_eff)
    assert abs(_force_on_second(sim, d0)) < 1e-9 * f_max
    assert _force_on_second(sim, d0 * 0.99 if d0 > 0 else d0 * 1.01) < 0
    assert _force_on_second(sim, d0 * 1.01 if d0 > 0 else d0 * 0.99) > 0


def _hanging(weight_over_max, start):
    """A sphere under a ceiling plane; returns (initial z, final z, still in contact)."""
    radius = 1e-3
    mass = 4 / 3 * math.pi * radius**3 * SOIL.density
    weight = mass * 9.81
    gamma = weight / (weight_over_max * 3 * math.pi * radius)
    e_eff = effective_youngs_modulus(SOIL, STEEL)
    r_eff = radius
    a_of_max = (2.25 * math.pi * gamma * r_eff**2 / e_eff) ** (1 / 3)
    if start == "equilibrium":   # F(a) = -W on the stable side of the largest tension
        a = brentq(lambda a: jkr_force_exact(a, r_eff, e_eff, gamma) + weight, a_of_max, 10 * a_of_max,
                   xtol=1e-30, rtol=1e-15)
    else:                        # at the largest tension
        a = a_of_max
    delta = a * a / r_eff - math.sqrt(4 * math.pi * gamma * a / e_eff)
    ceiling = 0.01
    z0 = ceiling - radius + delta
    ip_w = InteractionPair(("soil", "steel"), 0.5, 0.5, 0.0, gamma)
    ip_p = InteractionPair(("soil", "soil"), 0.5, 0.5, 0.0, 0.0)
    sim = Simulation([SOIL, STEEL], [ip_p, ip_w],
                     ParticleSet(position=[[0, 0, z0]], radius=[radius], material="soil"),
                     [PlaneWall(point=(0, 0, ceiling), normal=(0, 0, -1), material="steel")])
    sim.run(0.02)
    z1 = sim.positions[0, 2]
    cut = cutoff_exact(r_eff, e_eff, gamma)
    return z0, z1, (z1 - (ceiling - radius)) >= cut


def test_hanging_sphere_stays_below_largest_tension():
    z0, z1, attached = _hanging(0.9, "equilibrium")
    assert attached
    assert abs(z1 - z0) < 1e-9


def test_hanging_sphere_falls_above_largest_tension():
    z0, z1, attached = _hanging(1.1, "max_tension")
    assert not attached
    assert z0 - z1 > 1e-3     # well on its way down


def test_fast_reduced_radius_matches_the_closed_form():
    # the pair loop's α(Δ) (cubic table start + one Newton step) against the closed form, over
    # the table, its edges and the closed-form fallback beyond it
    from demcal.dem.contact import ALPHA_TABLE_LO, ALPHA_TABLE_STEP, jkr_reduced_radius_fast

    hi = ALPHA_TABLE_LO + 4090 * ALPHA_TABLE_STEP
    deltas = np.concatenate([np.linspace(-1.186, 45.0, 20001),
                             ALPHA_TABLE_LO + ALPHA_TABLE_STEP * np.arange(4091),
                             [ALPHA_TABLE_LO - 1e-12, hi - 1e-12, hi, hi + 1e-12],
                             np.logspace(1, 10, 50)])
    for big in deltas:
        assert jkr_reduced_radius_fast(big) == pytest.approx(jkr_reduced_radius(big), rel=4e-15)
