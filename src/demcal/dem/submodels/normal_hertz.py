"""normal ``hertz``: Hertz elastic contact, no cohesion (Johnson, *Contact Mechanics*, §4).

a = √(R*δ), F = (4/3) E* √R* δ^{3/2} for δ > 0; nothing acts beyond touch.
"""

import math

import numba

from demcal.dem.submodels.base import SubModel

MODEL = SubModel("normal", "hertz", __name__, doc="Hertz, no cohesion")


@numba.njit(cache=True, inline="always")
def force(delta, r_eff, e_eff, pre):
    """``(touch, a, F_el, F_rep, F_pulloff)`` at overlap ``delta`` (m), N."""
    if delta <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    a = math.sqrt(r_eff * delta)
    f = 4.0 * e_eff * a * a * a / (3.0 * r_eff)
    return True, a, f, f, 0.0


@numba.njit(cache=True)
def prepare(r_eff, e_eff):
    """No per-pair constant."""
    return 0.0


@numba.njit(cache=True)
def reach(r_eff, e_eff, pre):
    """Acts only in overlap: reach 0."""
    return 0.0
