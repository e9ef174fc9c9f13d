"""normal ``jkr_edem_v1``: EDEM's "Hertz-Mindlin with JKR Cohesion" (V1), non-hysteretic.

The force follows the stable JKR branch (:func:`demcal.dem.contact.jkr_contact`)
wherever δ ≥ δ_c, approaching or separating: two spheres attract from δ_c on, before
they touch. δ_c = Δ_c L²/R* with L = (πγR*²/E*)^{1/3} (:func:`~demcal.dem.contact.jkr_cutoff`).
With γ = 0 it is Hertz. F_pulloff = 3πγR* (the largest tension) is reported for the
friction-limit slot.
"""

import numba

from demcal.dem.contact import jkr_contact, jkr_cutoff_scaled, jkr_length
from demcal.dem.submodels.base import Param, SubModel

MODEL = SubModel("normal", "jkr_edem_v1", __name__,
                 params=(Param("surface_energy", doc="JKR surface energy γ, J/m²"),),
                 doc="EDEM JKR V1: stable JKR branch from δ_c on, no hysteresis")


@numba.njit(cache=True, inline="always")
def force(delta, r_eff, e_eff, pre, surface_energy):
    """``(touch, a, F_el, F_rep, F_pulloff)``; ``pre`` is the JKR length L (m)."""
    return jkr_contact(delta, r_eff, e_eff, surface_energy, pre)


@numba.njit(cache=True)
def prepare(r_eff, e_eff, surface_energy):
    """JKR length L = (πγR*²/E*)^{1/3} (m); 0 when γ = 0."""
    if surface_energy <= 0.0:
        return 0.0
    return jkr_length(r_eff, e_eff, surface_energy)


@numba.njit(cache=True)
def reach(r_eff, e_eff, pre, surface_energy):
    """|δ_c| = -Δ_c L²/R* (m); 0 when γ = 0."""
    if surface_energy <= 0.0:
        return 0.0
    return -jkr_cutoff_scaled(r_eff, pre)
