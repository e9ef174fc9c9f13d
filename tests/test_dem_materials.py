"""Materials, interaction pairs and effective quantities against hand-computed values."""

import math

import pytest

from demcal.dem.materials import (
    InteractionPair,
    Material,
    damping_beta,
    effective_mass,
    effective_radius,
    effective_shear_modulus,
    effective_youngs_modulus,
    hertz_contact_time,
    hertz_max_overlap,
    jkr_cutoff_overlap,
    rayleigh_time_step,
)
from demcal.errors import InputError

STEEL = Material("steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)
SOIL = Material("soil", density=1500.0, shear_modulus=1.0e7, poisson=0.35)


def test_youngs_modulus_from_shear_modulus():
    assert STEEL.youngs_modulus == pytest.approx(2 * 7.9e10 * 1.3, rel=1e-15)


def test_effective_moduli_by_hand():
    e_s, e_p = 2 * 7.9e10 * 1.3, 2 * 1e7 * 1.35
    e_star = 1 / ((1 - 0.09) / e_s + (1 - 0.35**2) / e_p)
    g_star = 1 / (2 * 1.7 * 1.3 / e_s + 2 * 1.65 * 1.35 / e_p)
    assert effective_youngs_modulus(STEEL, SOIL) == pytest.approx(e_star, rel=1e-14)
    assert effective_shear_modulus(SOIL, STEEL) == pytest.approx(g_star, rel=1e-14)
    # same material: E* = E / (2 (1 - ν²))
    assert effective_youngs_modulus(SOIL, SOIL) == pytest.approx(e_p / (2 * (1 - 0.35**2)))


def test_effective_radius_and_mass():
    assert effective_radius(1.0, 3.0) == pytest.approx(0.75)
    assert effective_radius(2.0) == 2.0           # wall: R* = R_i
    assert effective_mass(2.0, 2.0) == pytest.approx(1.0)
    assert effective_mass(5.0) == 5.0             # wall: m* = m_i


def test_rayleigh_time_step_by_hand():
    # T_R = π R sqrt(ρ/G) / (0.1631 ν + 0.8766)
    r, rho, g, nu = 1e-3, 1500.0, 1e7, 0.3
    expected = math.pi * 1e-3 * math.sqrt(1500.0 / 1e7) / (0.1631 * 0.3 + 0.8766)
    assert rayleigh_time_step(r, rho, g, nu) == pytest.approx(expected, rel=1e-14)
    assert expected == pytest.approx(4.1572e-5, rel=1e-4)


def test_damping_beta():
    assert damping_beta(1.0) == 0.0
    assert damping_beta(0.5) == pytest.approx(math.log(0.5) / math.sqrt(math.log(0.5) ** 2 + math.pi**2))
    assert -1 < damping_beta(0.01) < damping_beta(0.9) < 0


def test_hertz_formulas_consistent_with_integral():
    # t_c = 2 δ_max/v ∫0^1 du/sqrt(1 - u^{5/2}); check the 2.868 constant independently
    from scipy.integrate import quad

    integral = quad(lambda u: 1 / math.sqrt(1 - u**2.5), 0, 1)[0]
    m, r, e, v = 1e-3, 2e-3, 1e7, 0.7
    d_max = hertz_max_overlap(m, r, e, v)
    assert hertz_contact_time(m, r, e, v) == pytest.approx(2 * integral * d_max / v, rel=2e-4)
    # δ_max from energy: (1/2) m v² = (8/15) E* sqrt(R*) δ^{5/2}
    assert 0.5 * m * v**2 == pytest.approx(8 / 15 * e * math.sqrt(r) * d_max**2.5, rel=1e-12)


def test_jkr_cutoff_overlap_negative_and_scaling():
    assert jkr_cutoff_overlap(1e-3, 1e7, 0.0) == 0.0
    d1 = jkr_cutoff_overlap(1e-3, 1e7, 0.5)
    d8 = jkr_cutoff_overlap(8e-3, 1e7, 0.5)
    assert d1 < 0
    assert d8 / d1 == pytest.approx(2.0, rel=1e-12)   # δ_c ∝ R*^{1/3}


@pytest.mark.parametrize(
    "kwargs",
    [dict(density=-1.0, shear_modulus=1e7, poisson=0.3),
     dict(density=1000.0, shear_modulus=0.0, poisson=0.3),
     dict(density=1000.0, shear_modulus=1e7, poisson=0.5)],
)
def test_bad_material(kwargs):
    with pytest.raises(InputError):
        Material("x", **kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [dict(restitution=0.0, static_friction=0.5, rolling_friction=0.1),
     dict(restitution=1.2, static_friction=0.5, rolling_friction=0.1),
     dict(restitution=0.5, static_friction=-0.1, rolling_friction=0.1),
     dict(restitution=0.5, static_friction=0.5, rolling_friction=0.1, surface_energy=-1.0)],
)
def test_bad_interaction(kwargs):
    with pytest.raises(InputError):
        InteractionPair(("a", "b"), **kwargs)
