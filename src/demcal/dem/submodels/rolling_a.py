"""rolling ``A``: EDEM's standard rolling friction (type A).

The torque on body i is -μ_r F_crit R_i ω̂_i (F_crit = F_rep with EDEM's limit); the
kernel returns its magnitude per unit radius, μ_r F_crit, which the gather applies along
-ω̂_i, clamped so that one step can stop the spin but never reverse it.
"""

import numba

from demcal.dem.submodels.base import Param, SubModel

MODEL = SubModel("rolling", "A", __name__,
                 params=(Param("rolling_friction", doc="rolling friction μ_r"),),
                 doc="EDEM type A: -μ_r F_rep R ω̂", contact_torque=False)


@numba.njit(cache=True, inline="always")
def torque(nx, ny, nz, wrx, wry, wrz, a, e_eff, r_eff, i_roll, f_crit, dt, mu_r):
    """``(M(3), T_a)``: no contact torque; T_a = μ_r F_crit (N)."""
    if mu_r > 0.0:
        return 0.0, 0.0, 0.0, mu_r * f_crit
    return 0.0, 0.0, 0.0, 0.0
