"""rolling ``sds``: LAMMPS's spring-dashpot-slider rolling resistance (``rolling sds``).

With n_L = -n (LAMMPS's normal, from j to i) the rolling velocity is
v_rl = R* (ω_i - ω_j) × n_L (Wang et al. 2015, eq. 31); the rolling displacement ψ (m, in
the history) is rotated into the tangent plane (when its normal part matters) and
advanced by v_rl dt; the pseudo-force F_r = -k_roll ψ - γ_roll v_rl is capped at
μ_roll F_crit (then ψ is reset so that spring plus dashpot carry the cap;
:func:`demcal.dem.contact.spring_dashpot_slider`). The torque on i
is R* n_L × F_r (j gets its negative). ψ does not change sign when i and j swap.
"""

import numba

from demcal.dem.contact import spring_dashpot_slider
from demcal.dem.submodels.base import Param, SubModel

MODEL = SubModel("rolling", "sds", __name__,
                 params=(Param("rolling_stiffness", doc="k_roll, N/m"),
                         Param("rolling_damping_coefficient", doc="γ_roll, N·s/m"),
                         Param("rolling_friction", doc="μ_roll")),
                 history=(1.0, 1.0, 1.0),
                 doc="LAMMPS sds: spring-dashpot-slider on the rolling displacement")


@numba.njit(cache=True, inline="always")
def torque(nx, ny, nz, wrx, wry, wrz, a, e_eff, r_eff, i_roll, f_crit, dt,
           k_roll, gamma_roll, mu_roll, h, k, o):
    """``(M(3), T_a)``: the torque on i (j gets -M), N·m; T_a = 0."""
    lx = -nx
    ly = -ny
    lz = -nz
    vx = r_eff * (wry * lz - wrz * ly)
    vy = r_eff * (wrz * lx - wrx * lz)
    vz = r_eff * (wrx * ly - wry * lx)
    # the pseudo-force is F_r = -(k_roll ψ + γ_roll v_rl)
    gx, gy, gz, px, py, pz = spring_dashpot_slider(
        h[k, o], h[k, o + 1], h[k, o + 2], lx, ly, lz, vx, vy, vz,
        k_roll, gamma_roll, mu_roll * f_crit, dt)
    fx = -gx
    fy = -gy
    fz = -gz
    h[k, o] = px
    h[k, o + 1] = py
    h[k, o + 2] = pz
    return (r_eff * (ly * fz - lz * fy), r_eff * (lz * fx - lx * fz),
            r_eff * (lx * fy - ly * fx), 0.0)
