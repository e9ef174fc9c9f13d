"""Materials, interaction pairs and the effective contact quantities (DESIGN §3).

A :class:`Material` is given, as in EDEM, by its shear modulus ``G``, Poisson ratio ``ν``
and density ``ρ``; Young's modulus follows as ``E = 2G(1 + ν)``. An
:class:`InteractionPair` holds the properties of the contact between two materials
(restitution, static and rolling friction, JKR surface energy); every pair that can touch
has its own.

Effective quantities of a contact between bodies *i* and *j*::

    1/E* = (1 - ν_i²)/E_i + (1 - ν_j²)/E_j
    1/G* = 2(2 - ν_i)(1 + ν_i)/E_i + 2(2 - ν_j)(1 + ν_j)/E_j
    1/R* = 1/R_i + 1/R_j          (a wall: R* = R_i)
    m*   = (1/m_i + 1/m_j)^-1     (a wall: m* = m_i)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from demcal.errors import InputError

#: Constant of the Hertz contact time, t_c = HERTZ_TIME_CONSTANT (m*²/(R* E*² v))^{1/5}.
#: 2.868 = 2 (15/16)^{2/5} ∫₀¹ du / √(1 - u^{5/2}) (Johnson, *Contact Mechanics*, §11.4).
HERTZ_TIME_CONSTANT = 2.868


@dataclass(frozen=True)
class Material:
    """A bulk material of particles or walls.

    Parameters
    ----------
    name : str
        Name the interaction pairs and particles refer to.
    density : float
        ρ, kg/m³.
    shear_modulus : float
        G, Pa.
    poisson : float
        ν, dimensionless, in (-1, 0.5).
    """

    name: str
    density: float
    shear_modulus: float
    poisson: float

    def __post_init__(self) -> None:
        if not self.name:
            raise InputError("material: empty name")
        for key in ("density", "shear_modulus"):
            val = getattr(self, key)
            if not (math.isfinite(val) and val > 0):
                raise InputError(f"material {self.name!r}: {key} must be positive, got {val}")
        if not (-1.0 < self.poisson < 0.5):
            raise InputError(
                f"material {self.name!r}: poisson must lie in (-1, 0.5), got {self.poisson}"
            )

    @property
    def youngs_modulus(self) -> float:
        """E = 2G(1 + ν), Pa."""
        return 2.0 * self.shear_modulus * (1.0 + self.poisson)

    def rayleigh_time_step(self, radius: float) -> float:
        """Rayleigh time step of a particle of this material and ``radius`` (m), s."""
        return rayleigh_time_step(radius, self.density, self.shear_modulus, self.poisson)


@dataclass(frozen=True)
class InteractionPair:
    """Contact properties of two materials (order-free).

    Parameters
    ----------
    materials : tuple[str, str]
        The two material names (may be equal).
    restitution : float or None
        Coefficient of restitution e in (0, 1] (the ``edem`` damping; unused by
        ``viscoelastic``, where it may be None).
    static_friction : float
        Coulomb coefficient μ_s ≥ 0.
    rolling_friction : float
        Rolling friction coefficient μ_r ≥ 0 (dimensionless, EDEM's definition; μ_roll of
        LAMMPS's ``sds``).
    surface_energy : float
        JKR surface energy γ ≥ 0, J/m²; 0 gives Hertz.
    eta_n0 : float, optional
        LAMMPS's viscoelastic damping η_n0 ≥ 0, 1/(m·s): F_d = -η_n0 a m* v_n.
    rolling_stiffness : float, optional
        k_roll > 0 of the ``sds`` rolling model, N/m.
    rolling_damping_coefficient : float, optional
        γ_roll ≥ 0 of the ``sds`` rolling model, N·s/m.
    """

    materials: tuple[str, str]
    restitution: float | None
    static_friction: float
    rolling_friction: float
    surface_energy: float = 0.0
    eta_n0: float | None = None
    rolling_stiffness: float | None = None
    rolling_damping_coefficient: float | None = None

    def __post_init__(self) -> None:
        if len(self.materials) != 2:
            raise InputError(f"interaction {self.materials!r}: give exactly two material names")
        object.__setattr__(self, "materials", (str(self.materials[0]), str(self.materials[1])))
        name = "-".join(self.materials)
        if self.restitution is not None and not (0.0 < self.restitution <= 1.0):
            raise InputError(
                f"interaction {name}: restitution must lie in (0, 1], got {self.restitution}"
            )
        for key in ("static_friction", "rolling_friction", "surface_energy"):
            val = getattr(self, key)
            if not (math.isfinite(val) and val >= 0):
                raise InputError(f"interaction {name}: {key} must be >= 0, got {val}")
        for key in ("eta_n0", "rolling_damping_coefficient"):
            val = getattr(self, key)
            if val is not None and not (math.isfinite(val) and val >= 0):
                raise InputError(f"interaction {name}: {key} must be >= 0, got {val}")
        k = self.rolling_stiffness
        if k is not None and not (math.isfinite(k) and k > 0):
            raise InputError(f"interaction {name}: rolling_stiffness must be > 0, got {k}")

    @property
    def key(self) -> frozenset[str]:
        """The order-free pair of material names."""
        return frozenset(self.materials)


def effective_youngs_modulus(a: Material, b: Material) -> float:
    """E* with 1/E* = (1 - ν_a²)/E_a + (1 - ν_b²)/E_b, Pa."""
    return 1.0 / (
        (1.0 - a.poisson**2) / a.youngs_modulus + (1.0 - b.poisson**2) / b.youngs_modulus
    )


def effective_shear_modulus(a: Material, b: Material) -> float:
    """G* with 1/G* = 2(2 - ν_a)(1 + ν_a)/E_a + 2(2 - ν_b)(1 + ν_b)/E_b, Pa (EDEM's form)."""
    return 1.0 / (
        2.0 * (2.0 - a.poisson) * (1.0 + a.poisson) / a.youngs_modulus
        + 2.0 * (2.0 - b.poisson) * (1.0 + b.poisson) / b.youngs_modulus
    )


def effective_radius(r_i: float, r_j: float = math.inf) -> float:
    """R* = (1/R_i + 1/R_j)^-1, m; ``r_j = inf`` (the default) is a wall: R* = R_i."""
    if math.isinf(r_j):
        return r_i
    return r_i * r_j / (r_i + r_j)


def effective_mass(m_i: float, m_j: float = math.inf) -> float:
    """m* = (1/m_i + 1/m_j)^-1, kg; ``m_j = inf`` (the default) is a wall: m* = m_i."""
    if math.isinf(m_j):
        return m_i
    return m_i * m_j / (m_i + m_j)


def damping_beta(restitution: float) -> float:
    """β = ln e / √(ln² e + π²) of the EDEM damping law (negative; 0 for e = 1)."""
    le = math.log(restitution)
    return le / math.sqrt(le * le + math.pi**2)


def rayleigh_time_step(radius: float, density: float, shear_modulus: float, poisson: float) -> float:
    """Rayleigh time step T_R = π R √(ρ/G) / (0.1631 ν + 0.8766), s.

    The time a Rayleigh surface wave takes to cross a particle of radius ``radius`` (m);
    the usual DEM step is a fraction of it for the smallest particle (Li et al. 2005).
    """
    return math.pi * radius * math.sqrt(density / shear_modulus) / (0.1631 * poisson + 0.8766)


def hertz_contact_time(m_eff: float, r_eff: float, e_eff: float, speed: float) -> float:
    """Duration of an elastic Hertz impact, t_c = 2.868 (m*²/(R* E*² v))^{1/5}, s.

    ``speed`` is the normal impact speed (relative, for two spheres), m/s.
    """
    return HERTZ_TIME_CONSTANT * (m_eff**2 / (r_eff * e_eff**2 * speed)) ** 0.2


def hertz_max_overlap(m_eff: float, r_eff: float, e_eff: float, speed: float) -> float:
    """Largest overlap of an elastic Hertz impact, δ_max = (15 m* v² / (16 E* √R*))^{2/5}, m."""
    return (15.0 * m_eff * speed**2 / (16.0 * e_eff * math.sqrt(r_eff))) ** 0.4


def jkr_cutoff_overlap(r_eff: float, e_eff: float, surface_energy: float) -> float:
    """JKR cut-off overlap δ_c = a_c²/R* - √(4πγa_c/E*) (≤ 0), m; 0 when γ = 0.

    a_c = [9πγR*²/(2E*) (3/4 - 1/√2)]^{1/3} (DESIGN §3; EDEM's JKR V1). The one
    definition is :func:`demcal.dem.contact.jkr_cutoff` (the reach of the JKR sub-models).
    """
    from demcal.dem.contact import jkr_cutoff

    return float(jkr_cutoff(float(r_eff), float(e_eff), float(surface_energy)))
