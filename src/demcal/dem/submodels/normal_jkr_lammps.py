"""normal ``jkr_lammps``: LAMMPS's ``pair_style granular ... jkr`` (hysteretic).

The same JKR curve as EDEM (same γ: largest tension 3πγR*), but contact starts at touch
(δ > 0) and, once made, persists while δ > -δ_p, the pull-off distance
δ_p = (3π²/16)^{1/3} (R*γ²/E*²)^{1/3} (LAMMPS ``pulloff_distance``): the point of the
stable branch where the tension is largest, F = -3πγR*. Beyond it the contact breaks.
One history float per contact records the touch.
"""

import math

import numba

from demcal.dem.contact import jkr_contact
from demcal.dem.submodels.base import Param, SubModel
from demcal.dem.submodels.normal_jkr_edem_v1 import prepare  # noqa: F401 (the JKR length L)

MODEL = SubModel("normal", "jkr_lammps", __name__,
                 params=(Param("surface_energy", doc="JKR surface energy γ, J/m²"),),
                 history=(1.0,),
                 doc="LAMMPS jkr: contact from touch, persists to the pull-off distance")

_PULLOFF = (3.0 * math.pi**2 / 16.0) ** (1.0 / 3.0)


@numba.njit(cache=True, inline="always")
def pulloff_distance(r_eff, e_eff, surface_energy):
    """δ_p = (3π²/16)^{1/3} (R*γ²/E*²)^{1/3}, m (positive)."""
    return _PULLOFF * (r_eff * surface_energy * surface_energy / (e_eff * e_eff)) ** (1.0 / 3.0)


@numba.njit(cache=True, inline="always")
def force(delta, r_eff, e_eff, pre, surface_energy, h, k, o):
    """``(touch, a, F_el, F_rep, F_pulloff)``; ``h[k, o]`` > 0 while in contact."""
    if h[k, o] > 0.0:
        if surface_energy > 0.0:
            if delta <= -pulloff_distance(r_eff, e_eff, surface_energy):
                return False, 0.0, 0.0, 0.0, 0.0
        elif delta <= 0.0:
            return False, 0.0, 0.0, 0.0, 0.0
    elif delta <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    touch, a, f, f_rep, f_pulloff = jkr_contact(delta, r_eff, e_eff, surface_energy, pre)
    if touch:
        h[k, o] = 1.0
    return touch, a, f, f_rep, f_pulloff


@numba.njit(cache=True)
def reach(r_eff, e_eff, pre, surface_energy):
    """The pull-off distance δ_p (m); 0 when γ = 0."""
    if surface_energy <= 0.0:
        return 0.0
    return pulloff_distance(r_eff, e_eff, surface_energy)
