"""friction_limit ``repulsive``: EDEM's limit, F_crit = F_rep = 4E*a³/(3R*).

The Coulomb cap is μ_s F_rep and the rolling caps use F_rep (the repulsive part of the
JKR force, so that cohesion raises friction)."""

import numba

from demcal.dem.submodels.base import SubModel

MODEL = SubModel("friction_limit", "repulsive", __name__, doc="EDEM: μ F_rep")


@numba.njit(cache=True, inline="always")
def limit(f_el, f_rep, f_pulloff, f_n):
    """F_crit = F_rep, N."""
    return f_rep
