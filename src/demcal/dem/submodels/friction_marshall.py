"""friction_limit ``marshall``: LAMMPS's cohesive limit, F_crit = |F_ne + 2 F_pulloff|.

F_ne is the elastic (undamped) normal force and F_pulloff = 3πγR* (Marshall 2009; LAMMPS
``gran_normal_fncrit_cohesive``)."""

import numba

from demcal.dem.submodels.base import SubModel

MODEL = SubModel("friction_limit", "marshall", __name__, doc="LAMMPS: μ |F_ne + 2F_pulloff|")


@numba.njit(cache=True, inline="always")
def limit(f_el, f_rep, f_pulloff, f_n):
    """F_crit = |F_ne + 2F_pulloff|, N."""
    return abs(f_el + 2.0 * f_pulloff)
