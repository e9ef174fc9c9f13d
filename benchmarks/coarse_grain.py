"""Coarse-graining the AoR test: the same material and instrument with spheres k times larger
(issue 22, item 2; measured on the scale ladder, docs/fidelity.md "Coarse-graining").

**Measured, not kept in the package.** On the paper preset's instrument, k = 2 turned the
presets' material's Gaussian heap (35.8 ± 0.5°) into a dome the Gaussian method refuses, with
a height/diameter angle 9-16° steeper, by either cohesion rule: no closer to the paper level
than the mid preset, at 4× its cost. The rules live here, with the ladder that measures them
(``fidelity_ladder.py --levels paper-cg2 paper-cg2-bulk``), so that anyone can rerun them.

A DEM run's cost grows with the number of spheres and the number of steps: spheres k times
larger fill the same instrument with k³ fewer of them, and the Rayleigh step grows with the
radius, so a run costs about k⁴ less. Coarse-graining keeps the instrument (funnel, disc,
drop height) and changes the spheres by similarity rules, so that the coarse run stands for
the fine one; how well it does is a measurement (docs/fidelity.md, "Coarse-graining"), not
a guarantee. Rocky's coarse-grain model warns that results "might differ significantly".

The rules, for a scale factor k (radius_coarse = k · radius):

- **Geometry**: radii (mean and sd) × k; the instrument unchanged. Thakur, Ooi & Ahmadian
  (2016), Powder Technol. 293, 130-137, scale the particles within a fixed sample.
- **Material and friction**: density, shear modulus, Poisson's ratio, restitution, sliding and
  rolling friction unchanged (all dimensionless or intensive). Hertz's normal stiffness
  k_n = 2E*√(R*δ) then grows ∝ k at a similar overlap δ/R, the linear scaling of stiffness
  with size that Thakur et al. found needed. The rolling torque μr·R*·F_n of EDEM's type A
  grows with R* by itself.
- **Amount and feed**: the count of spheres and the feed rate ÷ k³, so that the same mass
  is fed at the same mass rate (``total_mass`` is kept as it is).
- **Cohesion**, two rules (``cohesion_rule``):
  - ``"bond"`` (default): surface energy × k², which keeps the Bond number
    Bo = F_pull-off / (m g) ∝ γR / R³ = γ / R² (JKR's pull-off ∝ γR*; docs/cohesion.md): each sphere
    clings to its neighbours as strongly, relative to its weight, as a fine one.
  - ``"bulk"``: surface energy × k, which makes the pull-off ∝ R², Thakur et al.'s finding
    for the bulk (adhesive force ∝ d²): the cohesive force per unit area of a cross-section
    of the bulk, hence its cohesive strength, is unchanged.
  For γ = 0 the rules agree.
- **Settling**: the kinetic-energy threshold per sphere × k³, the same rms speed.

Only particle-scale quantities change, so a coarse run of the paper preset is still the
study's instrument: 150 mm disc, outlet 150 mm up. The outlet must stay several sphere
diameters wide (Beverloo's rule: about 6 for free flow), which :func:`outlet_diameters` checks.
"""

from __future__ import annotations

import copy
import math
from typing import Literal

from demcal.errors import InputError

#: the leaf keys the rules change, as ``--set`` paths
CHANGED = ("particles.radius_mean", "particles.radius_sd", "particles.count", "particles.feed_rate",
           "particle_particle.surface_energy", "particle_steel.surface_energy",
           "run.settled_kinetic_energy")

CohesionRule = Literal["bond", "bulk"]

#: outlet diameters per sphere diameter below which a funnel's flow stops (Beverloo et al.
#: 1961: free-flowing grains arch over an outlet narrower than ~6 diameters)
MIN_OUTLET_DIAMETERS = 6.0


def surface_energy_factor(k: float, rule: CohesionRule = "bond") -> float:
    """The factor on the surface energy (J/m²) for spheres k times larger: k² keeps the
    Bond number, k keeps the bulk's cohesive strength (Thakur et al. 2016)."""
    if rule == "bond":
        return k * k
    if rule == "bulk":
        return k
    raise InputError(f"cohesion_rule {rule!r}: expected 'bond' or 'bulk'")


def check_scale(k: float, source: str = "coarse_grain") -> float:
    """A scale factor must be a finite number ≥ 1 (1: no change)."""
    try:
        k = float(k)
    except (TypeError, ValueError):
        raise InputError(f"{source}: expected a number ≥ 1, got {k!r}") from None
    if not math.isfinite(k) or k < 1.0:
        raise InputError(f"{source} = {k:g}: expected a number ≥ 1 (1 = the fine spheres; "
                         "2 = spheres twice as large, about 16× cheaper)")
    return k


def coarse_grain(config: dict, k: float, rule: CohesionRule = "bond") -> dict:
    """A resolved scene config (a dict: ``ReposeConfig.model_dump()``) with spheres k times
    larger by the rules of the module docstring; the input is not changed.

    Tables and keys the scene lacks are left alone, so any scene with ``particles``,
    ``particle_particle`` / ``particle_steel`` and ``run`` tables can be coarse-grained.
    """
    k = check_scale(k)
    out = copy.deepcopy(config)
    if k == 1.0:
        return out
    gamma_factor = surface_energy_factor(k, rule)
    p = out.get("particles")
    if isinstance(p, dict):
        for key in ("radius_mean", "radius_sd"):
            if p.get(key) is not None:
                p[key] = float(p[key]) * k
        if p.get("count") is not None:
            p["count"] = max(1, int(math.ceil(int(p["count"]) / k**3)))
        if p.get("feed_rate") is not None:
            p["feed_rate"] = float(p["feed_rate"]) / k**3
    for table in ("particle_particle", "particle_steel"):
        t = out.get(table)
        if isinstance(t, dict) and t.get("surface_energy") is not None:
            t["surface_energy"] = float(t["surface_energy"]) * gamma_factor
    run = out.get("run")
    if isinstance(run, dict) and run.get("settled_kinetic_energy") is not None:
        run["settled_kinetic_energy"] = float(run["settled_kinetic_energy"]) * k**3
    return out


def outlet_diameters(config: dict) -> float | None:
    """The funnel's outlet over the largest sphere's diameter (None without a funnel)."""
    f, p = config.get("funnel"), config.get("particles")
    if not (isinstance(f, dict) and isinstance(p, dict)) or f.get("outlet_diameter") is None:
        return None
    r_max = float(p["radius_mean"]) + float(p.get("truncation_sd", 3.0)) * float(p.get("radius_sd") or 0.0)
    return float(f["outlet_diameter"]) / (2 * r_max)


def check_outlet(config: dict, source: str = "coarse_grain") -> None:
    """Refuse a coarse-grained funnel whose outlet is under ~6 sphere diameters: it would
    jam by the spheres' size alone, not by the material."""
    n = outlet_diameters(config)
    if n is not None and n < MIN_OUTLET_DIAMETERS:
        raise InputError(
            f"{source}: the funnel's outlet is {n:.1f} diameters of the largest coarse sphere, "
            f"under {MIN_OUTLET_DIAMETERS:g} (Beverloo: the flow arches and stops); use a "
            "smaller scale factor")


def coarse_sets(fine: dict, k: float, rule: CohesionRule = "bond") -> list[str]:
    """The ``--set`` overrides that coarse-grain the resolved config ``fine`` (a dict) by
    ``k``: one ``key=value`` per changed leaf (:data:`CHANGED`), the outlet checked."""
    coarse = coarse_grain(fine, k, rule)
    check_outlet(coarse)
    out = []
    for path in CHANGED:
        node = coarse
        for part in path.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if node is not None:
            out.append(f"{path}={node!r}")
    return out
