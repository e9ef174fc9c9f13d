"""A contact sub-model written as a user would: linear cohesion (test fixture).

normal ``linear_cohesion``: Hertz repulsion plus a cohesive force proportional to the
contact area, F = (4/3)E*√R* δ^{3/2} - k_c π a², a = √(R*δ) (EDEM's "linear cohesion",
k_c in J/m³ = N/m²). It acts only in overlap (reach 0). This file and one registry line
(``REGISTRY.with_model(MODEL)``) are all it takes.
"""

import math

import numba

from demcal.dem.slots import Param, SubModel

MODEL = SubModel("normal", "linear_cohesion", __name__,
                 params=(Param("cohesion_energy_density", doc="k_c, J/m³"),),
                 doc="Hertz + linear cohesion k_c A")


@numba.njit(inline="always")
def force(delta, r_eff, e_eff, pre, k_c):
    if delta <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    a = math.sqrt(r_eff * delta)
    f_rep = 4.0 * e_eff * a * a * a / (3.0 * r_eff)
    return True, a, f_rep - k_c * math.pi * a * a, f_rep, 0.0


@numba.njit
def prepare(r_eff, e_eff, k_c):
    return 0.0


@numba.njit
def reach(r_eff, e_eff, pre, k_c):
    return 0.0
