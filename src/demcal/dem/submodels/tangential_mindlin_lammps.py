"""tangential ``mindlin_lammps``: LAMMPS's ``tangential mindlin NULL 1.0 μ_s``.

k_t = 8G*a (NULL: from the material), F_t = k_t ξ + c_t v_t (c_t from the damping slot),
capped at μ_s F_crit (:func:`demcal.dem.contact.spring_dashpot_slider`). It differs from EDEM's form in two places: the spring is rotated
into the tangent plane only when its normal part matters (|ξ·n| k_t > 1e-10 F_cap), and
on sliding ξ is reset so that spring plus damping carry the cap, ξ = (F_cap - c_t v_t)/k_t
(and F_t = 0 when ξ = 0). Sign convention as :mod:`.tangential_mindlin`.
"""

import numba

from demcal.dem.contact import spring_dashpot_slider
from demcal.dem.submodels.base import Param, SubModel

MODEL = SubModel("tangential", "mindlin_lammps", __name__,
                 params=(Param("static_friction", doc="Coulomb coefficient μ_s"),),
                 history=(-1.0, -1.0, -1.0),
                 doc="LAMMPS mindlin: spring + damping reset to the cap when sliding")


@numba.njit(cache=True, inline="always")
def force(nx, ny, nz, vtx, vty, vtz, a, g_eff, c_t, f_crit, dt, mu_s, h, k, o):
    """The tangential force on i (N); the spring ξ (m) lives in ``h[k, o:o + 3]``."""
    fx, fy, fz, xx, xy, xz = spring_dashpot_slider(
        h[k, o], h[k, o + 1], h[k, o + 2], nx, ny, nz, vtx, vty, vtz,
        8.0 * g_eff * a, c_t, mu_s * f_crit, dt)
    h[k, o] = xx
    h[k, o + 1] = xy
    h[k, o + 2] = xz
    return fx, fy, fz
