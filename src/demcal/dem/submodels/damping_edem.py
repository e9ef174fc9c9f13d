"""damping ``edem``: EDEM's restitution damping (Tsuji-type, DESIGN §3).

c_n = -2√(5/6) β √(S_n m*), S_n = 2E*a; c_t likewise with S_t = 8G*a;
β = ln e / √(ln² e + π²). With γ = 0 a binary impact rebounds with exactly e.
"""

import numba

from demcal.dem.contact import damping_coefficient
from demcal.dem.materials import damping_beta
from demcal.dem.submodels.base import Param, SubModel

MODEL = SubModel("damping", "edem", __name__,
                 params=(Param("restitution", column="damping_beta", convert=damping_beta,
                               doc="coefficient of restitution e"),),
                 doc="EDEM: from the restitution, c = -2√(5/6) β √(S m*)")


@numba.njit(cache=True, inline="always")
def coefficients(a, e_eff, g_eff, m_eff, beta):
    """``(c_n, c_t)``, N·s/m."""
    return (damping_coefficient(beta, 2.0 * e_eff * a, m_eff),
            damping_coefficient(beta, 8.0 * g_eff * a, m_eff))
