"""The Bond numbers a campaign's factor box spans, and the warning when they mean columns.

Bo = F_c/(m g) of the mean sphere (:mod:`demcal.dem.bond`) grows with the surface energies
and falls with the radius and the density, so over a box of factors its extremes lie on
the corners spanned by the factors that set those four keys; the other factors are held at
their centres. Above :data:`~demcal.dem.bond.COLUMN_BOND_NUMBER` poured spheres build
columns rather than heaps (docs/cohesion.md), and the AoR of such runs means little.
"""

from __future__ import annotations

import itertools
from pathlib import Path

from demcal.config.campaign import CampaignConfig, factor_centres, repose_for
from demcal.dem.bond import COLUMN_BOND_NUMBER

#: The repose-config keys the Bond number depends on.
BOND_KEYS = ("particle_particle.surface_energy", "particle_steel.surface_energy",
             "particles.radius_mean", "material.density")


def bond_number_range(cfg: CampaignConfig, here: Path) -> dict[str, tuple[float, float]]:
    """(smallest, largest) Bo over the factor box, for ``particle_particle`` and ``particle_wall``
    (repose scene only)."""
    from demcal.scenes.repose import bond_number

    centre = factor_centres(cfg.factors)
    moving = [f for f in cfg.factors if f.key in BOND_KEYS]
    seen: dict[str, list[float]] = {"particle_particle": [], "particle_wall": []}
    for corner in itertools.product(*[(f.low, f.high) for f in moving]):
        values = {**centre, **{f.key: v for f, v in zip(moving, corner)}}
        bo = bond_number(repose_for(cfg.base, here, values, seed=0))
        for k in seen:
            seen[k].append(bo[k])
    return {k: (min(v), max(v)) for k, v in seen.items()}


def bond_number_lines(cfg: CampaignConfig, here: Path) -> list[str]:
    """What ``demcal calibrate`` prints before running: the range, and a warning above Bo = 30
    (nothing for scenes other than ``repose``, whose cohesion law demcal does not know)."""
    if cfg.scene != "repose":
        return []
    rng = bond_number_range(cfg, here)

    def span(lo: float, hi: float) -> str:
        return f"{lo:.3g}" if abs(hi - lo) <= 1e-12 * max(abs(hi), 1.0) else f"{lo:.3g}–{hi:.3g}"

    lines = ["Bond number of the mean sphere over the factor box: particle-particle "
             f"{span(*rng['particle_particle'])}, particle-wall {span(*rng['particle_wall'])}"]
    top = max(hi for _, hi in rng.values())
    if top > COLUMN_BOND_NUMBER:
        lines.append(f"warning: Bond number up to {top:.3g} (above {COLUMN_BOND_NUMBER:g}): expect "
                     "columns, not heaps, in that part of the box (see docs/cohesion.md)")
    return lines
