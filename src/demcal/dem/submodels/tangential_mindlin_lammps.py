"""tangential ``mindlin_lammps``: LAMMPS's ``tangential mindlin NULL 1.0 μ_s``.

k_t = 8G*a (NULL: from the material), F_t = k_t ξ + c_t v_t (c_t from the damping slot),
capped at μ_s F_crit. It differs from EDEM's form in two places: the spring is rotated
into the tangent plane only when its normal part matters (|ξ·n| k_t > 1e-10 F_cap), and
on sliding ξ is reset so that spring plus damping carry the cap, ξ = (F_cap - c_t v_t)/k_t
(and F_t = 0 when ξ = 0). Sign convention as :mod:`.tangential_mindlin`.
"""

import math

import numba

from demcal.dem.contact import rotate_into_tangent_plane
from demcal.dem.slots import Param, SubModel

MODEL = SubModel("tangential", "mindlin_lammps", __name__,
                 params=(Param("static_friction", doc="Coulomb coefficient μ_s"),),
                 history=(-1.0, -1.0, -1.0),
                 doc="LAMMPS mindlin: spring + damping reset to the cap when sliding")

_EPSILON = 1e-10


@numba.njit(cache=True, inline="always")
def force(nx, ny, nz, vtx, vty, vtz, a, g_eff, c_t, f_crit, dt, mu_s, h, k, o):
    """The tangential force on i (N); the spring ξ (m) lives in ``h[k, o:o + 3]``."""
    k_t = 8.0 * g_eff * a
    cap = mu_s * f_crit
    xx = h[k, o]
    xy = h[k, o + 1]
    xz = h[k, o + 2]
    if abs(xx * nx + xy * ny + xz * nz) * k_t > _EPSILON * cap:
        xx, xy, xz = rotate_into_tangent_plane(xx, xy, xz, nx, ny, nz)
    xx += vtx * dt
    xy += vty * dt
    xz += vtz * dt
    fx = k_t * xx + c_t * vtx
    fy = k_t * xy + c_t * vty
    fz = k_t * xz + c_t * vtz
    f2 = fx * fx + fy * fy + fz * fz
    if f2 > cap * cap:
        if xx * xx + xy * xy + xz * xz != 0.0:
            s = cap / math.sqrt(f2)
            fx *= s
            fy *= s
            fz *= s
            xx = (fx - c_t * vtx) / k_t
            xy = (fy - c_t * vty) / k_t
            xz = (fz - c_t * vtz) / k_t
        else:
            fx = 0.0
            fy = 0.0
            fz = 0.0
    h[k, o] = xx
    h[k, o + 1] = xy
    h[k, o + 2] = xz
    return fx, fy, fz
