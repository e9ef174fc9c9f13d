"""normal ``jkr_edem_v2``: EDEM's JKR V2, hysteretic (per-contact state).

Two surfaces approaching feel nothing until they touch (δ = 0); there the force jumps to
the JKR value of the stable branch at δ = 0: α⁴ = 4α gives α(0) = 4^{1/3}, a(0) = 4^{1/3} L
and F(0) = πγR* ((4/3)·4 - 4·2) = -(8/3)πγR*. The contact then follows the stable branch
(:func:`demcal.dem.contact.jkr_contact`) and persists on separation down to δ_c (as
V1), where it breaks. One history float per contact records that the surfaces touched.
"""

import numba

from demcal.dem.contact import jkr_contact
from demcal.dem.submodels.base import Param, SubModel
from demcal.dem.submodels.normal_jkr_edem_v1 import prepare, reach  # noqa: F401 (same δ_c)

MODEL = SubModel("normal", "jkr_edem_v2", __name__,
                 params=(Param("surface_energy", doc="JKR surface energy γ, J/m²"),),
                 history=(1.0,),
                 doc="EDEM JKR V2: contact from touch, persists to δ_c (hysteretic)")


@numba.njit(cache=True, inline="always")
def force(delta, r_eff, e_eff, pre, surface_energy, h, k, o):
    """``(touch, a, F_el, F_rep, F_pulloff)``; ``h[k, o]`` > 0 once the surfaces touched."""
    if h[k, o] <= 0.0 and delta <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    touch, a, f, f_rep, f_pulloff = jkr_contact(delta, r_eff, e_eff, surface_energy, pre)
    if touch:
        h[k, o] = 1.0
    return touch, a, f, f_rep, f_pulloff

