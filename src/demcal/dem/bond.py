"""The granular Bond number: how strongly cohesion beats a sphere's weight.

For JKR cohesion the largest tension a contact can carry (the pull-off force) is

    F_c = 3πγR*        (Johnson, Kendall & Roberts 1971; Johnson, *Contact Mechanics*, §5.5)

with γ the surface energy as EDEM and LAMMPS define it (both use this convention: EDEM's
JKR V1 and V2, LAMMPS's ``jkr``) and R* the effective radius, R/2 for two equal spheres and
R for a sphere on a flat wall. The Bond number of the mean sphere (radius R, density ρ) is

    Bo = F_c / (m g),      m = ρ (4/3) π R³.

Bo ≪ 1: cohesion is negligible, the heap is a free-flowing one. Bo of order 1–10: cohesion
steepens the heap (in demcal's quick AoR test, Bo ≈ 4 gives ~46°). Bo ≳ 30: a sphere hangs
on a neighbour with tens of times its weight; poured spheres build towers and columns, not
heaps (Bo ≈ 40 gave a ~70° tower; γ = 0.89 J/m² on 1 mm spheres of 1200 kg/m³, Bo ≈ 85,
a 74 mm column in both demcal and LAMMPS). Bo is what carries a cohesion calibration from
one particle size or engine to another, not γ itself (docs/cohesion.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from demcal.errors import InputError

#: Gravity of demcal's scenes (the engine's default), m/s².
GRAVITY = 9.81

#: Above this Bond number poured spheres are expected to build columns, not heaps.
COLUMN_BOND_NUMBER = 30.0


def jkr_pull_off_force(surface_energy: float, r_eff: float) -> float:
    """Largest JKR tension F_c = 3πγR* (N) for surface energy γ (J/m²) and R* (m)."""
    if not (math.isfinite(surface_energy) and surface_energy >= 0):
        raise InputError(f"surface_energy must be >= 0, got {surface_energy}")
    if not (math.isfinite(r_eff) and r_eff > 0):
        raise InputError(f"effective radius must be positive, got {r_eff}")
    return 3.0 * math.pi * surface_energy * r_eff


def normal_law_pull_off(normal: str, surface_energy: float, r_eff: float, e_eff: float,
                        registry=None) -> float:
    """Largest tension (N) of the registered normal sub-model ``normal``, asked of the law.

    The sub-model's own kernel is evaluated at touch (δ = 0, contact already made for the
    hysteretic laws) and its ``F_pulloff`` returned: 3πγR* for every JKR law, 0 for Hertz.
    ``surface_energy`` (J/m²) is the only interaction key a normal law may read here.
    """
    import numpy as np

    if registry is None:
        from demcal.dem.submodels.registry import REGISTRY as registry
    model = registry.get("normal", normal)
    values = {"surface_energy": float(surface_energy)}
    unknown = [p.name for p in model.params if p.name not in values]
    if unknown:
        raise InputError(f"normal model {normal!r}: cannot compute its pull-off force "
                         f"(needs {', '.join(unknown)})")
    params = [values[p.name] for p in model.params]
    k = model.kernels
    pre = k.prepare(r_eff, e_eff, *params)
    hist = (np.ones((1, len(model.history))),  0, 0) if model.history else ()
    return float(k.force(0.0, r_eff, e_eff, pre, *params, *hist)[4])


def sphere_weight(radius: float, density: float, gravity: float = GRAVITY) -> float:
    """m g = ρ (4/3)πR³ g (N) of a sphere of radius R (m) and density ρ (kg/m³)."""
    if not (radius > 0 and density > 0 and gravity > 0):
        raise InputError(f"radius, density and gravity must be positive, got {radius}, "
                         f"{density}, {gravity}")
    return density * 4.0 / 3.0 * math.pi * radius**3 * gravity


@dataclass(frozen=True)
class BondNumbers:
    """Bond numbers Bo = F_c/(m g) of the mean sphere (dimensionless)."""

    particle_particle: float   # two mean spheres, R* = R/2
    particle_wall: float       # a mean sphere on a flat wall, R* = R

    def as_dict(self) -> dict[str, float]:
        return {"particle_particle": self.particle_particle, "particle_wall": self.particle_wall}

    @property
    def largest(self) -> float:
        return max(self.particle_particle, self.particle_wall)


def bond_numbers(radius: float, density: float, surface_energy_pp: float,
                 surface_energy_pw: float, gravity: float = GRAVITY,
                 pull_off=jkr_pull_off_force) -> BondNumbers:
    """Bond numbers of the mean sphere against another mean sphere and against a wall.

    Parameters
    ----------
    radius : mean sphere radius R (m).
    density : particle density ρ (kg/m³).
    surface_energy_pp, surface_energy_pw : γ of the particle-particle and particle-wall
        interactions (J/m²).
    gravity : g (m/s²).
    pull_off : ``f(γ, R*) -> F_c`` (N), the normal law's largest tension; default the JKR
        3πγR* shared by EDEM's JKR and LAMMPS's ``jkr``.

    Returns
    -------
    BondNumbers with Bo_pp = F_c(γ_pp, R/2)/(m g) and Bo_pw = F_c(γ_pw, R)/(m g).

    Examples
    --------
    >>> bo = bond_numbers(1e-3, 1200.0, 0.89, 0.0)
    >>> round(bo.particle_particle, 1), bo.particle_wall
    (85.1, 0.0)
    """
    w = sphere_weight(radius, density, gravity)
    return BondNumbers(particle_particle=pull_off(surface_energy_pp, radius / 2.0) / w,
                       particle_wall=pull_off(surface_energy_pw, radius) / w)
