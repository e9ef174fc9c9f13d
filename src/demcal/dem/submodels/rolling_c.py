"""rolling ``C``: elastic-plastic spring-dashpot rolling resistance (EPSD; Ai et al. 2011).

k_r = 2.25 S_n μ_r² R*² (S_n = 2E*a), cap μ_r R* F_crit, viscous part η_r 2√(I_r k_r)
while below the cap (:func:`demcal.dem.contact.rolling_type_c`). η_r is the run option
``rolling_damping``. The spring torque on i lives in the history.
"""

import math

import numba

from demcal.dem.contact import rolling_type_c
from demcal.dem.submodels.base import Param, SubModel

MODEL = SubModel("rolling", "C", __name__,
                 params=(Param("rolling_friction", doc="rolling friction μ_r"),
                         Param("rolling_damping", doc="viscous damping ratio η_r", option=True)),
                 history=(-1.0, -1.0, -1.0), needs_inertia=True,
                 doc="EDEM type C (EPSD): spring-dashpot with a plastic cap")


@numba.njit(cache=True, inline="always")
def torque(nx, ny, nz, wrx, wry, wrz, a, e_eff, r_eff, i_roll, f_crit, dt, mu_r, eta_r, h, k, o):
    """``(M(3), T_a)``: the torque on i (j gets -M), N·m; T_a = 0."""
    if mu_r <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    k_r = 2.25 * (2.0 * e_eff * a) * mu_r * mu_r * r_eff * r_eff
    c_r = eta_r * 2.0 * math.sqrt(i_roll * k_r)
    mcx, mcy, mcz, mrx, mry, mrz = rolling_type_c(
        h[k, o], h[k, o + 1], h[k, o + 2], nx, ny, nz, wrx, wry, wrz,
        k_r, mu_r * r_eff * f_crit, c_r, dt)
    h[k, o] = mrx
    h[k, o + 1] = mry
    h[k, o + 2] = mrz
    return mcx, mcy, mcz, 0.0
