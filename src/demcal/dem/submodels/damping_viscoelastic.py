"""damping ``viscoelastic``: LAMMPS's ``damping viscoelastic``: c_n = η_n0 a m*.

The normal damping force is -η_n0 a m* v_n. The tangential coefficient is 1.0 × c_n, as
LAMMPS's ``tangential mindlin NULL 1.0`` gives.
"""

import numba

from demcal.dem.submodels.base import Param, SubModel

MODEL = SubModel("damping", "viscoelastic", __name__,
                 params=(Param("eta_n0", doc="LAMMPS η_n0, 1/(m·s)"),),
                 doc="LAMMPS viscoelastic: c_n = c_t = η_n0 a m*")


@numba.njit(cache=True, inline="always")
def coefficients(a, e_eff, g_eff, m_eff, eta_n0):
    """``(c_n, c_t)``, N·s/m."""
    c = eta_n0 * a * m_eff
    return c, c
