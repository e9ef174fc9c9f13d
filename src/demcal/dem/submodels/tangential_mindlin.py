"""tangential ``mindlin``: EDEM's Mindlin no-slip spring with history and Coulomb cap.

S_t = 8G*a; F_t = S_t ξ + c_t v_t, capped at μ_s F_crit; when sliding, ξ is reset so that
the spring alone carries the cap (:func:`demcal.dem.contact.tangential_mindlin`).
"""

import numba

from demcal.dem.contact import tangential_mindlin
from demcal.dem.submodels.base import Param, SubModel

MODEL = SubModel("tangential", "mindlin", __name__,
                 params=(Param("static_friction", doc="Coulomb coefficient μ_s"),),
                 history=(-1.0, -1.0, -1.0),
                 doc="EDEM Mindlin: spring reset to the cap when sliding")


@numba.njit(cache=True, inline="always")
def force(nx, ny, nz, vtx, vty, vtz, a, g_eff, c_t, f_crit, dt, mu_s, h, k, o):
    """The tangential force on i (N); the spring ξ (m) lives in ``h[k, o:o + 3]``."""
    ftx, fty, ftz, xix, xiy, xiz = tangential_mindlin(
        h[k, o], h[k, o + 1], h[k, o + 2], nx, ny, nz, vtx, vty, vtz,
        8.0 * g_eff * a, c_t, mu_s * f_crit, dt)
    h[k, o] = xix
    h[k, o + 1] = xiy
    h[k, o + 2] = xiz
    return ftx, fty, ftz
