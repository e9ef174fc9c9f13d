"""Contact sub-model dispatch, written by ``demcal.dem.slots.dispatch_source``.

Do not edit: regenerate with ``python -m demcal.dem.slots`` after changing
``demcal.dem.submodels.registry`` (a test checks that this file is current).
"""

import numba

import demcal.dem.submodels.damping_edem as damping_edem
import demcal.dem.submodels.damping_viscoelastic as damping_viscoelastic
import demcal.dem.submodels.friction_marshall as friction_marshall
import demcal.dem.submodels.friction_repulsive as friction_repulsive
import demcal.dem.submodels.normal_hertz as normal_hertz
import demcal.dem.submodels.normal_jkr_edem_v1 as normal_jkr_edem_v1
import demcal.dem.submodels.normal_jkr_edem_v2 as normal_jkr_edem_v2
import demcal.dem.submodels.normal_jkr_lammps as normal_jkr_lammps
import demcal.dem.submodels.rolling_a as rolling_a
import demcal.dem.submodels.rolling_c as rolling_c
import demcal.dem.submodels.rolling_sds as rolling_sds
import demcal.dem.submodels.tangential_mindlin as tangential_mindlin
import demcal.dem.submodels.tangential_mindlin_lammps as tangential_mindlin_lammps

N_HISTORY = 7
COLUMNS = ('e_eff', 'g_eff', 'defined', 'surface_energy', 'damping_beta', 'eta_n0', 'static_friction', 'rolling_friction', 'rolling_damping', 'rolling_stiffness', 'rolling_damping_coefficient')


@numba.njit(cache=True, inline="always")
def normal_force(model, t, mi, mj, h, k, delta, r_eff, pre):
    if model == 0:
        return normal_jkr_edem_v1.force(delta, r_eff, t[mi, mj, 0], pre, t[mi, mj, 3])
    elif model == 1:
        return normal_hertz.force(delta, r_eff, t[mi, mj, 0], pre)
    elif model == 2:
        return normal_jkr_edem_v2.force(delta, r_eff, t[mi, mj, 0], pre, t[mi, mj, 3], h, k, 6)
    elif model == 3:
        return normal_jkr_lammps.force(delta, r_eff, t[mi, mj, 0], pre, t[mi, mj, 3], h, k, 6)
    return False, 0.0, 0.0, 0.0, 0.0


@numba.njit(cache=True, inline="always")
def normal_prepare(model, t, mi, mj, r_eff):
    if model == 0:
        return normal_jkr_edem_v1.prepare(r_eff, t[mi, mj, 0], t[mi, mj, 3])
    elif model == 1:
        return normal_hertz.prepare(r_eff, t[mi, mj, 0])
    elif model == 2:
        return normal_jkr_edem_v2.prepare(r_eff, t[mi, mj, 0], t[mi, mj, 3])
    elif model == 3:
        return normal_jkr_lammps.prepare(r_eff, t[mi, mj, 0], t[mi, mj, 3])
    return 0.0


@numba.njit(cache=True, inline="always")
def normal_reach(model, t, mi, mj, r_eff, pre):
    if model == 0:
        return normal_jkr_edem_v1.reach(r_eff, t[mi, mj, 0], pre, t[mi, mj, 3])
    elif model == 1:
        return normal_hertz.reach(r_eff, t[mi, mj, 0], pre)
    elif model == 2:
        return normal_jkr_edem_v2.reach(r_eff, t[mi, mj, 0], pre, t[mi, mj, 3])
    elif model == 3:
        return normal_jkr_lammps.reach(r_eff, t[mi, mj, 0], pre, t[mi, mj, 3])
    return 0.0


@numba.njit(cache=True, inline="always")
def damping_coefficients(model, t, mi, mj, a, m_eff):
    if model == 0:
        return damping_edem.coefficients(a, t[mi, mj, 0], t[mi, mj, 1], m_eff, t[mi, mj, 4])
    elif model == 1:
        return damping_viscoelastic.coefficients(a, t[mi, mj, 0], t[mi, mj, 1], m_eff, t[mi, mj, 5])
    return 0.0, 0.0


@numba.njit(cache=True, inline="always")
def friction_limit(model, t, mi, mj, f_el, f_rep, f_pulloff, f_n):
    if model == 0:
        return friction_repulsive.limit(f_el, f_rep, f_pulloff, f_n)
    elif model == 1:
        return friction_marshall.limit(f_el, f_rep, f_pulloff, f_n)
    return 0.0


@numba.njit(cache=True, inline="always")
def tangential_force(model, t, mi, mj, h, k, nx, ny, nz, vtx, vty, vtz, a, c_t, f_crit, dt):
    if model == 0:
        return tangential_mindlin.force(nx, ny, nz, vtx, vty, vtz, a, t[mi, mj, 1], c_t, f_crit, dt, t[mi, mj, 6], h, k, 0)
    elif model == 1:
        return tangential_mindlin_lammps.force(nx, ny, nz, vtx, vty, vtz, a, t[mi, mj, 1], c_t, f_crit, dt, t[mi, mj, 6], h, k, 0)
    return 0.0, 0.0, 0.0


@numba.njit(cache=True, inline="always")
def rolling_torque(model, t, mi, mj, h, k, nx, ny, nz, wrx, wry, wrz, a, r_eff, i_roll, f_crit, dt):
    if model == 0:
        return rolling_a.torque(nx, ny, nz, wrx, wry, wrz, a, t[mi, mj, 0], r_eff, i_roll, f_crit, dt, t[mi, mj, 7])
    elif model == 1:
        return rolling_c.torque(nx, ny, nz, wrx, wry, wrz, a, t[mi, mj, 0], r_eff, i_roll, f_crit, dt, t[mi, mj, 7], t[mi, mj, 8], h, k, 3)
    elif model == 2:
        return rolling_sds.torque(nx, ny, nz, wrx, wry, wrz, a, t[mi, mj, 0], r_eff, i_roll, f_crit, dt, t[mi, mj, 9], t[mi, mj, 10], t[mi, mj, 7], h, k, 3)
    return 0.0, 0.0, 0.0, 0.0


@numba.njit(cache=True, inline="always")
def rolling_needs_inertia(model):
    return model == 1
