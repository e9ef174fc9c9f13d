"""Velocity-Verlet for translation and rotation of spheres (inertia 2/5 m R²).

One step of length dt::

    v  += dt/2 · a(t);   ω += dt/2 · α(t);   x += dt · v          (:func:`drift`)
    a(t+dt), α(t+dt) from the forces at x(t+dt)                      (forces.gather)
    v  += dt/2 · a(t+dt); ω += dt/2 · α(t+dt)                        (forces.gather)

Contact damping and friction see the half-step velocities, as in LAMMPS. A sphere's
orientation is not needed by any sub-model and is not integrated. Fixed particles do not
move. :func:`drift` also returns what the run loop watches: the largest displacement since
the last neighbour rebuild, the largest speed, the number of non-finite states and the
number of particles outside the domain box. ``forces.gather`` can fuse the same operations
into its loop: both call the per-particle :func:`kick_drift_particle` and
:func:`watch_particle` (inlined, same floating-point flags, so the results are bit-identical).
"""

from __future__ import annotations

import math

import numba
from numba import prange


@numba.njit(cache=True, inline="always", error_model="numpy")
def kick_drift_particle(x, v, w, acc, alpha, i, half, dt):
    """First half kick and drift of one free particle ``i``; returns ``(|v|², finite)``.

    ``finite`` is False when the new state (speed, position, spin) holds a NaN or an
    infinity. Inlined into :func:`drift` and ``forces.gather`` (neither uses fastmath,
    which would hide the NaN), so both run the same operations in the same order.
    """
    v0 = v[i, 0] + half * acc[i, 0]
    v1 = v[i, 1] + half * acc[i, 1]
    v2 = v[i, 2] + half * acc[i, 2]
    v[i, 0] = v0
    v[i, 1] = v1
    v[i, 2] = v2
    w[i, 0] += half * alpha[i, 0]
    w[i, 1] += half * alpha[i, 1]
    w[i, 2] += half * alpha[i, 2]
    x[i, 0] += dt * v0
    x[i, 1] += dt * v1
    x[i, 2] += dt * v2
    s2 = v0 * v0 + v1 * v1 + v2 * v2
    finite = math.isfinite(s2 + x[i, 0] + x[i, 1] + x[i, 2] + w[i, 0] + w[i, 1] + w[i, 2])
    return s2, finite


@numba.njit(cache=True, inline="always", error_model="numpy")
def watch_particle(x, x_ref, i, lo, hi):
    """Squared displacement of particle ``i`` since ``x_ref`` and whether it left [lo, hi]."""
    d0 = x[i, 0] - x_ref[i, 0]
    d1 = x[i, 1] - x_ref[i, 1]
    d2 = x[i, 2] - x_ref[i, 2]
    out = (x[i, 0] < lo[0] or x[i, 0] > hi[0] or x[i, 1] < lo[1] or x[i, 1] > hi[1]
           or x[i, 2] < lo[2] or x[i, 2] > hi[2])
    return d0 * d0 + d1 * d1 + d2 * d2, out


@numba.njit(cache=True, parallel=True, error_model="numpy")
def drift(x, v, w, acc, alpha, x_ref, fixed, active, dt, lo, hi):
    """First half kick and drift; returns ``(max_disp², max_speed², n_bad, n_out)``."""
    half = 0.5 * dt
    max_d2 = 0.0
    max_v2 = 0.0
    n_bad = 0
    n_out = 0
    for i in prange(x.shape[0]):
        if not active[i]:
            continue
        if not fixed[i]:
            s2, finite = kick_drift_particle(x, v, w, acc, alpha, i, half, dt)
            if not finite:
                n_bad += 1
            else:
                max_v2 = max(max_v2, s2)
        d2, out = watch_particle(x, x_ref, i, lo, hi)
        max_d2 = max(max_d2, d2)
        if out:
            n_out += 1
    return max_d2, max_v2, n_bad, n_out
