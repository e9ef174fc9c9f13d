"""Force loops: a race-free loop over candidate pairs into per-particle sums, then a
per-particle pass.

Pass 1 (:func:`pair_forces`) evaluates every particle pair once and adds its force, its
torques and its type-A rolling magnitude to both particles' accumulators (``acc``, N × 7).
The pairs run in blocks of consecutive particles, coloured so that the blocks of one
colour touch disjoint particles (:mod:`demcal.dem.pair_blocks`): each colour is a parallel
loop, no two iterations write to the same place, and every particle's sum has an order
fixed by the pair list, whatever the thread count. On request the pair loop also records
one row per pair (``out``, P × 7 or P × 10; diagnostics and tests): the force on i
(columns 0-2), n × F_t (3-5; the tangential torque on i is R_i n × F_t, on j R_j n × F_t),
the type-A rolling magnitude μ_r F_rep (6) and, when the rolling model has one
(:data:`PAIR_COLUMNS_TORQUE` columns), the rolling torque on i (7-9; j gets its negative).

Pass 2 (:func:`wall_forces`, parallel over the particles that have wall candidates) adds
their wall contacts to the same sums (each particle owns its wall candidates, so this is
race-free too). Pass 3 (:func:`gather`, parallel over particles) reads and clears each
particle's sums, applies gravity and type-A rolling friction, and finishes the
velocity-Verlet step with the second half kick.

The contact law is composed by :func:`contact` from the five sub-model slots of
:mod:`demcal.dem.slots`; ``models`` holds the chosen id per slot and the loops call only
the generated dispatch (:mod:`demcal.dem.submodels.dispatch`), so none of them knows a
particular law. Per-pair table ``table[mi, mj, :]`` (both orders filled): E*, G*, a defined
flag, then the columns the registered sub-models declare. ``pre[k]`` holds, per candidate
pair, the normal model's per-pair constant, its reach, the rolling inertia, R* and m* (set
by :func:`pair_prepare` for pairs new at a neighbour rebuild, carried over for the others:
two divisions fewer per pair and step in the pair loop).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import prange

from demcal.dem.integrate import kick_drift_particle, watch_particle
from demcal.dem.submodels.dispatch import (
    damping_coefficients, friction_limit, normal_force, normal_prepare, normal_reach,
    rolling_needs_inertia, rolling_torque, tangential_force,
)
from demcal.dem.sleep import _moving, _wall_moving
from demcal.dem.walls import TRIANGLE, wall_distance, wall_in_range

#: Floating-point freedoms granted to the pair loop (a few per cent faster): reassociation,
#: contraction into FMA, reciprocals, faster math functions; not "no NaN / no inf". Not
#: for the gather and drift: with this set combined numba's ``math.isfinite`` no longer
#: sees a NaN (checked), and the two must stay bit-identical to each other.
FASTMATH = {"reassoc", "contract", "arcp", "afn", "nsz"}
#: Columns of a particle's pair accumulator: force (3), torque (3), type-A magnitude.
ACC_COLUMNS = 7
#: Columns of the per-pair diagnostic row without and with a rolling contact torque.
PAIR_COLUMNS = 7
PAIR_COLUMNS_TORQUE = 10
#: Per-pair constants set at rebuilds (``pre``): the normal model's constant, its reach,
#: the rolling inertia, the reduced radius R* and the reduced mass m*.
PAIR_CONSTANTS = 5
#: Per-wall-candidate constants set at rebuilds (``w_pre``, :func:`wall_prepare`): the
#: normal model's constant and its reach.
WALL_CONSTANTS = 2


@numba.njit(cache=True, inline="always")
def contact(models, t, mi, mj, h, k, delta, nx, ny, nz, vx, vy, vz, wrx, wry, wrz,
            r_eff, m_eff, i_roll, pre, dt):
    """One contact of bodies i and j, composed from the slots ``models`` (ids, SLOTS order).

    ``n`` is the unit normal from i towards j, ``v`` the velocity of j's surface point
    relative to i's at the contact (rotation included), ``w_r = ω_i - ω_j``; ``t[mi, mj]``
    the pair's table row, ``h[k]`` its history row (updated in place), ``pre`` the normal
    model's per-pair constant. Returns ``(touch, F_n, F_t(3), M(3), T_a)``: F_n the normal
    force (repulsive positive, damping included: the force on i is -F_n n + F_t), the
    tangential force on i, the rolling torque on i (j gets -M) and the type-A magnitude per
    unit radius (the caller multiplies by its own R and applies it along -ω̂).
    """
    touch, a, f_el, f_rep, f_pulloff = normal_force(models[0], t, mi, mj, h, k, delta, r_eff,
                                                    pre)
    if not touch:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    vn = vx * nx + vy * ny + vz * nz
    vtx = vx - vn * nx
    vty = vy - vn * ny
    vtz = vz - vn * nz
    c_n, c_t = damping_coefficients(models[1], t, mi, mj, a, m_eff)
    f_n = f_el - c_n * vn
    f_crit = friction_limit(models[2], t, mi, mj, f_el, f_rep, f_pulloff, f_n)
    ftx, fty, ftz = tangential_force(models[3], t, mi, mj, h, k, nx, ny, nz, vtx, vty, vtz,
                                     a, c_t, f_crit, dt)
    mcx, mcy, mcz, t_a = rolling_torque(models[4], t, mi, mj, h, k, nx, ny, nz, wrx, wry, wrz,
                                        a, r_eff, i_roll, f_crit, dt)
    return True, f_n, ftx, fty, ftz, mcx, mcy, mcz, t_a


@numba.njit(cache=True, inline="always")
def _pair_force(k, i, j, x, v, w, radius, mass, mat, table, pre, hist, models, dt):
    """Pair ``k`` = (i, j): ``(touch, F_i (3), n × F_t (3), T_a, M_i (3))``.

    F_i is the force on i (j gets -F_i), n × F_t the cross product whose R-multiples are the
    tangential torques (R_i n × F_t on i, R_j n × F_t on j), T_a the type-A rolling
    magnitude per unit radius, M_i the rolling torque on i (j gets -M_i). Updates the
    pair's history; zeroes it when the pair is out of contact.
    """
    dx = x[j, 0] - x[i, 0]
    dy = x[j, 1] - x[i, 1]
    dz = x[j, 2] - x[i, 2]
    d2 = dx * dx + dy * dy + dz * dz
    ri = radius[i]
    rj = radius[j]
    # quick range test first, on d² (the reach beyond touch, set at the rebuild): most
    # candidates of a loose region, and a quarter of a dense packing's, are out of range
    cut = ri + rj + pre[k, 1]
    if d2 > 0.0 and d2 <= cut * cut:
        d = math.sqrt(d2)
        delta = ri + rj - d
        r_eff = pre[k, 3]
        inv = 1.0 / d
        nx = dx * inv
        ny = dy * inv
        nz = dz * inv
        # velocity of j's surface point relative to i's: v_j - v_i - (R_i ω_i + R_j ω_j) × n
        ox = ri * w[i, 0] + rj * w[j, 0]
        oy = ri * w[i, 1] + rj * w[j, 1]
        oz = ri * w[i, 2] + rj * w[j, 2]
        vx = v[j, 0] - v[i, 0] - (oy * nz - oz * ny)
        vy = v[j, 1] - v[i, 1] - (oz * nx - ox * nz)
        vz = v[j, 2] - v[i, 2] - (ox * ny - oy * nx)
        m_eff = pre[k, 4]
        touch, f_n, ftx, fty, ftz, mcx, mcy, mcz, t_a = contact(
            models, table, mat[i], mat[j], hist, k, delta, nx, ny, nz, vx, vy, vz,
            w[i, 0] - w[j, 0], w[i, 1] - w[j, 1], w[i, 2] - w[j, 2],
            r_eff, m_eff, pre[k, 2], pre[k, 0], dt)
        if touch:
            return (True, ftx - f_n * nx, fty - f_n * ny, ftz - f_n * nz,
                    ny * ftz - nz * fty, nz * ftx - nx * ftz, nx * fty - ny * ftx, t_a,
                    mcx, mcy, mcz)
    for h in range(hist.shape[1]):
        hist[k, h] = 0.0
    return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@numba.njit(cache=True, inline="always")
def _record(out, k, touch, fx, fy, fz, cx, cy, cz, ta, mx, my, mz):
    """Write pair ``k``'s results into its diagnostic row (module docstring's columns)."""
    if not touch:
        for h in range(out.shape[1]):
            out[k, h] = 0.0
        return
    out[k, 0] = fx
    out[k, 1] = fy
    out[k, 2] = fz
    out[k, 3] = cx
    out[k, 4] = cy
    out[k, 5] = cz
    out[k, 6] = ta
    if out.shape[1] >= PAIR_COLUMNS_TORQUE:
        out[k, 7] = mx
        out[k, 8] = my
        out[k, 9] = mz


@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=FASTMATH)
def pair_forces(x, v, w, radius, mass, mat, table, start, pi, pj, block, colours, spill, pre,
                hist, acc, out, models, dt, asleep, wake, sleep_on, wake_speed):
    """Evaluate every candidate pair once and add its results to both particles' ``acc``.

    ``acc`` (N, :data:`ACC_COLUMNS`: force, torque, type-A magnitude; zero on entry, the
    gather reads and clears it). The pairs run block by block in ``colours`` parallel
    sweeps and the ``spill`` pairs serially after them (:mod:`demcal.dem.pair_blocks`), so
    no two iterations write to the same place and each particle's sum has a fixed order.
    With ``out`` of one row per pair (else 0 rows) each pair's results are also recorded
    there (diagnostics).

    With ``sleep_on`` (:mod:`demcal.dem.sleep`) a pair of two sleepers (``asleep``) is
    skipped, its history frozen, and a sleeper is flagged in ``wake`` when the awake sphere
    it touches moves faster than ``wake_speed`` (m/s) or when their contact ends.
    """
    n = x.shape[0]
    record = out.shape[0] > 0
    n_blocks = (n + block - 1) // block
    for c in range(colours):
        for q in prange((n_blocks - c + colours - 1) // colours):
            b = c + q * colours
            lim = (b + colours) * block
            for k in range(start[b * block], start[min(b * block + block, n)]):
                if pj[k] < lim:                 # else a spill pair: added after the colours
                    _add_pair(k, x, v, w, radius, mass, mat, table, pi, pj, pre, hist, acc,
                              out, record, models, dt, asleep, wake, sleep_on, wake_speed)
    for s in range(spill.shape[0]):
        _add_pair(spill[s], x, v, w, radius, mass, mat, table, pi, pj, pre, hist, acc, out,
                  record, models, dt, asleep, wake, sleep_on, wake_speed)


@numba.njit(cache=True, inline="always")
def _add_pair(k, x, v, w, radius, mass, mat, table, pi, pj, pre, hist, acc, out, record,
              models, dt, asleep, wake, sleep_on, wake_speed):
    """Pair ``k``'s force and torques added to its two particles' sums (and its row)."""
    i = pi[k]
    j = pj[k]
    sleeper = -1
    had_contact = False
    if sleep_on:
        if asleep[i] and asleep[j]:
            return                      # two sleepers: not computed, history frozen
        if asleep[i] or asleep[j]:
            sleeper = i if asleep[i] else j
            for h in range(hist.shape[1]):
                had_contact = had_contact or hist[k, h] != 0.0
    touch, px, py, pz, cx, cy, cz, pa, mx, my, mz = _pair_force(
        k, i, j, x, v, w, radius, mass, mat, table, pre, hist, models, dt)
    if touch:
        ri = radius[i]
        rj = radius[j]
        acc[i, 0] += px
        acc[i, 1] += py
        acc[i, 2] += pz
        acc[i, 3] += ri * cx + mx
        acc[i, 4] += ri * cy + my
        acc[i, 5] += ri * cz + mz
        acc[i, 6] += pa
        acc[j, 0] -= px
        acc[j, 1] -= py
        acc[j, 2] -= pz
        acc[j, 3] += rj * cx - mx
        acc[j, 4] += rj * cy - my
        acc[j, 5] += rj * cz - mz
        acc[j, 6] += pa
    if sleeper >= 0:
        if touch:
            a = j if sleeper == i else i
            if _moving(v, w, radius, a, wake_speed):
                wake[sleeper] = 1
        elif had_contact:
            wake[sleeper] = 1           # the contact ended: its support or its load went
    if record:
        _record(out, k, touch, px, py, pz, cx, cy, cz, pa, mx, my, mz)


#: Two triangle contacts of one mesh are the same contact when their normals differ by less
#: than this (squared) and their distances by less than _SAME_DIST × R.
_SAME_N2 = 1e-10
_SAME_DIST = 1e-9
#: A triangle contact is a face contact when |n · face normal| > 1 - _FACE_TOL.
_FACE_TOL = 1e-12


@numba.njit(cache=True, inline="always")
def _wall_reach(models, ri, table, mi, me):
    """The normal model's per-pair constant and reach for particle i on a wall (R* = R_i)."""
    pre = normal_prepare(models[0], table, mi, me, ri)
    return pre, normal_reach(models[0], table, mi, me, ri, pre)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def wall_prepare(w_start, w_elem, w_mat, radius, mat, table, models, w_pre):
    """Per wall candidate, at rebuilds: the normal model's constant and its reach (m), with
    R* = R_i (:data:`WALL_CONSTANTS` columns of ``w_pre``, filled in place and returned).

    The wall pass (:func:`wall_forces`) would otherwise evaluate them for every candidate at
    every step (for JKR a cube root each: 15 % of the gather's time on a packing in a box,
    when the walls were still part of it).
    """
    for i in prange(w_start.shape[0] - 1):
        for q in range(w_start[i], w_start[i + 1]):
            pre, reach = _wall_reach(models, radius[i], table, mat[i], w_mat[w_elem[q]])
            w_pre[q, 0] = pre
            w_pre[q, 1] = reach
    return w_pre


@numba.njit(cache=True, inline="always")
def _is_face_contact(params, nx, ny, nz):
    """Is the normal along the triangle's face normal (closest point inside the face)?"""
    ax = params[3] - params[0]
    ay = params[4] - params[1]
    az = params[5] - params[2]
    bx = params[6] - params[0]
    by = params[7] - params[1]
    bz = params[8] - params[2]
    fx = ay * bz - az * by
    fy = az * bx - ax * bz
    fz = ax * by - ay * bx
    dot = (fx * nx + fy * ny + fz * nz) / math.sqrt(fx * fx + fy * fy + fz * fz)
    return abs(dot) > 1.0 - _FACE_TOL


@numba.njit(cache=True)
def _redundant_triangle_contact(q, i, x, ri, w_start, w_elem, w_kind, w_params, w_wall, w_pre,
                                dist, nx, ny, nz):
    """Should the contact of particle i with triangle candidate ``q`` be dropped?

    A sphere on a mesh touches the shared edge or vertex of neighbouring triangles through
    each of them; counting every one would double the force. Within one mesh wall: (1) a
    contact at the same point (same normal and distance) and of the same sort (face, or edge
    / vertex) as an earlier candidate is dropped; (2) an edge or vertex contact is dropped
    when the particle has a face contact with the same mesh (the face carries it).
    """
    e = w_elem[q]
    face = _is_face_contact(w_params[e], nx, ny, nz)
    for q2 in range(w_start[i], w_start[i + 1]):
        if q2 == q:
            continue
        e2 = w_elem[q2]
        if w_kind[e2] != TRIANGLE or w_wall[e2] != w_wall[e]:
            continue
        d2, n2x, n2y, n2z = wall_distance(w_kind[e2], w_params[e2], x[i, 0], x[i, 1], x[i, 2])
        if not wall_in_range(w_pre[q2, 1], ri, d2):
            continue
        face2 = _is_face_contact(w_params[e2], n2x, n2y, n2z)
        if not face and face2:
            return True
        if q2 < q and face == face2:
            dn = (nx - n2x) ** 2 + (ny - n2y) ** 2 + (nz - n2z) ** 2
            if dn < _SAME_N2 and abs(dist - d2) < _SAME_DIST * ri:
                return True
    return False


@numba.njit(cache=True, inline="always")
def _wall_surface_velocity(w_motion, e, qx, qy, qz):
    """Velocity of element ``e``'s surface at the point q (m/s): v + ω × (q − c) from its
    motion row (velocity, angular velocity, a point of the spin axis)."""
    rx = qx - w_motion[e, 6]
    ry = qy - w_motion[e, 7]
    rz = qz - w_motion[e, 8]
    wx = w_motion[e, 3]
    wy = w_motion[e, 4]
    wz = w_motion[e, 5]
    return (w_motion[e, 0] + (wy * rz - wz * ry), w_motion[e, 1] + (wz * rx - wx * rz),
            w_motion[e, 2] + (wx * ry - wy * rx))


@numba.njit(cache=True, inline="always")
def _particle_sums(acc_pair, i):
    """Particle ``i``'s contact sums: force (3, N), torque (3, N·m), type-A μ_r F (N)."""
    return (acc_pair[i, 0], acc_pair[i, 1], acc_pair[i, 2], acc_pair[i, 3], acc_pair[i, 4],
            acc_pair[i, 5], acc_pair[i, 6])


@numba.njit(cache=True, parallel=True, error_model="numpy")
def wall_forces(x, v, w, radius, mass, inertia, mat, active, table, acc_pair, w_owner,
                w_start, w_elem, w_hist, w_kind, w_params, w_mat, w_wall, w_pre, w_motion,
                models, dt, asleep, wake, sleep_on, wake_reach):
    """Add every wall contact to its particle's sums ``acc_pair`` (as :func:`pair_forces`).

    ``w_motion`` (E, 9) holds each element's velocity, angular velocity and a point of its
    axis of spin (zero for a static wall; :mod:`demcal.dem.motion`): the contact sees the
    velocity of the wall's surface point relative to the particle's, and the particle's
    spin relative to the wall's.

    ``w_owner`` lists the particles that have wall candidates (set at rebuilds); each
    owns its candidates and their history, so the loop over them is race-free. A pass of
    its own rather than a part of :func:`gather`: the contact law inlined into the gather's
    loop over every particle made that loop half as slow again for all of them (1.56
    against 1.04 ms per step on the 50k packing), though only one sphere in eight there
    has a wall candidate.

    With ``sleep_on`` a sleeper's wall contacts are not computed (histories frozen); it is
    flagged in ``wake`` when a moving element comes within ``wake_reach`` (m, the neighbour
    skin) of its contact range: a wall that moves away breaks a contact within one step.
    """
    for s in prange(w_owner.shape[0]):
        i = w_owner[s]
        if not active[i]:
            continue
        ri = radius[i]
        if sleep_on and asleep[i]:
            for q in range(w_start[i], w_start[i + 1]):
                e = w_elem[q]
                if _wall_moving(w_motion, e):
                    dist, _, _, _ = wall_distance(w_kind[e], w_params[e], x[i, 0], x[i, 1],
                                                  x[i, 2])
                    if ri - dist >= -(w_pre[q, 1] + wake_reach):
                        wake[i] = 1
            continue
        fx, fy, fz, tx, ty, tz, ta = _particle_sums(acc_pair, i)
        mi = mat[i]
        for q in range(w_start[i], w_start[i + 1]):
            e = w_elem[q]
            dist, wnx, wny, wnz = wall_distance(w_kind[e], w_params[e], x[i, 0], x[i, 1], x[i, 2])
            me = w_mat[e]
            delta = ri - dist
            touch = False
            pre = w_pre[q, 0]
            in_range = wall_in_range(w_pre[q, 1], ri, dist)
            if in_range and w_kind[e] == TRIANGLE:
                in_range = not _redundant_triangle_contact(
                    q, i, x, ri, w_start, w_elem, w_kind, w_params, w_wall, w_pre,
                    dist, wnx, wny, wnz)
            if in_range:
                # normal from the particle towards the wall
                nx = -wnx
                ny = -wny
                nz = -wnz
                ox = ri * w[i, 0]
                oy = ri * w[i, 1]
                oz = ri * w[i, 2]
                # the wall's surface velocity at the contact point q = x_i - dist n_wall:
                # u = v_wall + ω_wall × (q - c_wall) (all zero for a static wall)
                ux, uy, uz = _wall_surface_velocity(w_motion, e, x[i, 0] - dist * wnx,
                                                    x[i, 1] - dist * wny, x[i, 2] - dist * wnz)
                # velocity of the wall's surface point relative to the particle's
                vx = ux - v[i, 0] - (oy * nz - oz * ny)
                vy = uy - v[i, 1] - (oz * nx - ox * nz)
                vz = uz - v[i, 2] - (ox * ny - oy * nx)
                i_roll = inertia[i] + mass[i] * ri * ri
                touch, f_n, ftx, fty, ftz, mcx, mcy, mcz, t_a = contact(
                    models, table, mi, me, w_hist, q, delta, nx, ny, nz, vx, vy, vz,
                    w[i, 0] - w_motion[e, 3], w[i, 1] - w_motion[e, 4],
                    w[i, 2] - w_motion[e, 5], ri, mass[i], i_roll, pre, dt)
                if touch:
                    fx += ftx - f_n * nx
                    fy += fty - f_n * ny
                    fz += ftz - f_n * nz
                    tx += ri * (ny * ftz - nz * fty) + mcx
                    ty += ri * (nz * ftx - nx * ftz) + mcy
                    tz += ri * (nx * fty - ny * ftx) + mcz
                    ta += t_a
            if not touch:
                for h in range(w_hist.shape[1]):
                    w_hist[q, h] = 0.0
        acc_pair[i, 0] = fx
        acc_pair[i, 1] = fy
        acc_pair[i, 2] = fz
        acc_pair[i, 3] = tx
        acc_pair[i, 4] = ty
        acc_pair[i, 5] = tz
        acc_pair[i, 6] = ta


@numba.njit(cache=True, parallel=True, error_model="numpy")
def gather(x, v, w, acc, alpha, radius, mass, inertia, fixed, active, gravity, acc_pair,
           dt, kick, drift_next, x_ref, lo, hi, asleep, quiet, wake, sleep_on, sleep_speed):
    """Per particle: its contacts' sums (pairs and walls), gravity and type-A rolling; kick.

    Writes the new accelerations ``acc``, ``alpha`` and then adds ``kick`` × them to ``v``
    and ``w`` (``kick`` = dt/2: the second half kick of velocity-Verlet; 0 for the first
    force evaluation of a run). Fixed particles get zero acceleration. With
    ``drift_next`` it goes on with the next step's first half kick and drift (one
    parallel loop fewer per step, when nobody looks at the state in between) and returns
    what :func:`~demcal.dem.integrate.drift` returns; otherwise zeros. Then, always: the
    number of sleepers flagged to wake, of sleepers, and of active particles.

    With ``sleep_on`` (:mod:`demcal.dem.sleep`) a sleeper stays as still as a fixed
    particle (a flagged one too: it moves from the next step on, with all its contacts),
    and each awake free sphere's ``quiet`` count goes up by one while ``|v|`` and ``R|ω|``
    are below ``sleep_speed`` (m/s) after the kick, else back to zero.
    """
    half = 0.5 * dt
    max_d2 = 0.0
    max_v2 = 0.0
    n_bad = 0
    n_out = 0
    n_wake = 0
    n_asleep = 0
    n_active = 0
    for i in prange(x.shape[0]):
        if not active[i]:
            continue
        n_active += 1
        still = fixed[i]
        if sleep_on and asleep[i]:
            still = True
            n_asleep += 1
            n_wake += wake[i]
        if still:
            for h in range(3):
                acc[i, h] = 0.0
                alpha[i, h] = 0.0
        ri = radius[i]
        # the contacts' sums (pair_forces, wall_forces), read and cleared for the next step
        fx, fy, fz, tx, ty, tz, ta = _particle_sums(acc_pair, i)
        for h in range(ACC_COLUMNS):
            acc_pair[i, h] = 0.0
        if not still:
            inv_i = 1.0 / inertia[i]
            if ta > 0.0:
                # type A: -μ_r F_rep R_i ω̂ summed over the contacts, along the spin ω* that
                # the other torques would leave at the next half step (ω* = ω + dt τ / I;
                # the kicks add dt α in all), clamped to I |ω*| / dt: it stops the spin
                # when it can and never reverses it. Opposing ω alone would leave a body
                # under a steady torque τ < μ_r F R spinning at dt τ / I: a creep that
                # scales with dt (a heap never came to rest).
                tdt = dt * inv_i
                sx = w[i, 0] + tdt * tx
                sy = w[i, 1] + tdt * ty
                sz = w[i, 2] + tdt * tz
                wn = math.sqrt(sx * sx + sy * sy + sz * sz)
                if wn > 0.0:
                    # the torque is -f ω*, f = min(μ_r F_rep R_i, I |ω*| / dt) / |ω*|
                    # (compared without dividing: one division per particle, not four)
                    mag = ta * ri
                    if mag * dt > inertia[i] * wn:
                        f = inertia[i] / dt
                    else:
                        f = mag / wn
                    tx -= f * sx
                    ty -= f * sy
                    tz -= f * sz
            inv_m = 1.0 / mass[i]
            acc[i, 0] = fx * inv_m + gravity[0]
            acc[i, 1] = fy * inv_m + gravity[1]
            acc[i, 2] = fz * inv_m + gravity[2]
            alpha[i, 0] = tx * inv_i
            alpha[i, 1] = ty * inv_i
            alpha[i, 2] = tz * inv_i
            for h in range(3):
                v[i, h] += kick * acc[i, h]
                w[i, h] += kick * alpha[i, h]
            if sleep_on:
                if _moving(v, w, radius, i, sleep_speed):
                    quiet[i] = 0
                else:
                    quiet[i] += 1
            if drift_next:
                # the next step's first half kick and drift, fused (the same inlined
                # function as integrate.drift: the results are bit-identical)
                s2, finite = kick_drift_particle(x, v, w, acc, alpha, i, half, dt)
                if not finite:
                    n_bad += 1
                else:
                    max_v2 = max(max_v2, s2)
        if drift_next:
            d2, out = watch_particle(x, x_ref, i, lo, hi)
            max_d2 = max(max_d2, d2)
            if out:
                n_out += 1
    return max_d2, max_v2, n_bad, n_out, n_wake, n_asleep, n_active


@numba.njit(cache=True, parallel=True, error_model="numpy")
def pair_prepare(pi, pj, radius, mass, inertia, mat, table, models, pre):
    """Per candidate pair, at rebuilds: the normal model's constant, its reach (m), the
    rolling inertia I_r = 1/(1/(I_i + m_i R_i²) + 1/(I_j + m_j R_j²)) (kg m²; 0 when the
    rolling model does not use it), R* = R_i R_j/(R_i + R_j) (m) and m* = m_i m_j/(m_i + m_j)
    (kg).

    Fills, in place, the rows of ``pre`` (P, :data:`PAIR_CONSTANTS`) that hold NaN (pairs
    new to the list; the neighbour build carries the others over) and returns it.
    """
    inertia_needed = rolling_needs_inertia(models[4])
    for k in prange(pi.shape[0]):
        if pre[k, 1] == pre[k, 1]:      # carried over (not NaN)
            continue
        i = pi[k]
        j = pj[k]
        r_eff = radius[i] * radius[j] / (radius[i] + radius[j])
        c = normal_prepare(models[0], table, mat[i], mat[j], r_eff)
        pre[k, 0] = c
        pre[k, 1] = normal_reach(models[0], table, mat[i], mat[j], r_eff, c)
        i_roll = 0.0
        if inertia_needed:
            ri = radius[i]
            rj = radius[j]
            i_roll = 1.0 / (1.0 / (inertia[i] + mass[i] * ri * ri)
                            + 1.0 / (inertia[j] + mass[j] * rj * rj))
        pre[k, 2] = i_roll
        pre[k, 3] = r_eff
        pre[k, 4] = mass[i] * mass[j] / (mass[i] + mass[j])
    return pre
