"""Sleeping spheres: spheres at rest leave the integration until something disturbs them.

One job: the rule (:class:`SleepRule`) and the two kernels that put spheres to sleep
(:func:`fall_asleep`) and wake them (:func:`wake_up`). The per-step parts live in the
loops they ride on (:mod:`demcal.dem.forces`): the pair loop skips the pairs of two
sleepers and flags a sleeper to wake, the wall pass flags a sleeper that a moving wall
touches, the gather counts each awake sphere's quiet steps and leaves sleepers still.

**Falling asleep** (checked every :attr:`SleepRule.check_fraction` of the hold, on a step
that is not fused with the next): a free sphere whose speed ``|v|`` and spin speed
``R|ω|`` have both stayed below :attr:`SleepRule.speed` for :attr:`SleepRule.hold_time`,
that rests on something (one contact at least), that touches no moving wall and no awake
sphere moving faster than :attr:`SleepRule.wake_speed` (which would wake it at once). A
sleeper's velocity, spin and accelerations are set to zero.

Issue 34 asked that all of a sleeper's contacts be with sleepers or static walls. In a
connected heap that rule lets nothing sleep while any one sphere in it moves: striking off
the spheres beside an awake one makes them awake ones in turn, and the cascade runs
through the whole heap (a settled 60-sphere pile, every sphere slower than 0.11 mm/s after
0.25 s: not one asleep, held awake by a few spheres spinning on the floor beside it). A quiet
neighbour is harmless here, because only a neighbour faster than the wake speed wakes a
sleeper.

**While asleep** it is not integrated; the contacts between two sleepers are not computed
and their spring histories stay as they were (frozen), as do its wall contacts'.

**Waking** (the sleeper and the sleepers touching it wake, one level; they move from the
next step on, with all their contacts):

- an awake sphere touching it moves faster than :attr:`SleepRule.wake_speed` (``|v|`` or
  ``R|ω|``): an impact, or a neighbour that has started to slide or roll;
- a contact with an awake sphere ends (its support, or a sphere it held, went);
- a moving wall (any velocity or spin) is within its contact range plus the neighbour
  skin (a wall that moves away breaks a contact within a step: 2.6 µm a step at 0.2 m/s
  against the 1.3 µm a 1 mm sphere of G = 1 MPa sinks into steel under its weight).

The issue that asked for sleeping (34) put a force threshold where the first rule tests a
speed. Under JKR a contact at rest carries any force between the pull-off (3πγR*, about
11× a 1 mm sphere's weight at γ = 0.15 J/m², 85× at 0.9) and its share of the heap's
weight: a force threshold either wakes every sleeper beside an awake sphere or misses real
loads, while the speed of the partner is zero at rest whatever the contact carries.

Everything here is deterministic (serial loops, fixed orders), so a run with sleeping
restarts from a checkpoint bit for bit, as one without.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from demcal.dem.walls import wall_distance, wall_in_range
from demcal.errors import InputError


@dataclass(frozen=True)
class SleepRule:
    """When a sphere falls asleep and when it wakes (module docstring).

    speed : m/s
        A sphere is quiet while ``|v|`` and ``R|ω|`` are below this. 1 mm/s is a fifth of
        the rms speed at the settle rule's kinetic energy (1e-10 J per 1 mm sphere of
        1500 kg/m³: 5.6 mm/s), so sleepers hold far less energy than a settled heap.
    hold_time : s
        How long a sphere must stay quiet before it may fall asleep. 0.02 s is some 50
        periods of a 1 mm sphere's contact vibration at G = 1 MPa (~4e-4 s), and a fifth of
        the settle rule's 0.1 s hold: a sphere that only passes through a slow moment
        (the top of a bounce, a turn in an avalanche) does not sleep.
    wake_speed : m/s
        An awake sphere touching a sleeper wakes it when it moves faster than this. Twice
        ``speed``: a neighbour that is itself quiet does not wake it, and a sphere does
        not flicker between asleep and awake on the threshold.
    check_fraction :
        The falling-asleep check runs every ``check_fraction × hold_time`` (so a sphere
        sleeps at most that much later than it could).
    """

    speed: float = 1e-3
    hold_time: float = 0.02
    wake_speed: float = 2e-3
    check_fraction: float = 0.1

    def __post_init__(self):
        for name in ("speed", "hold_time", "wake_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"sleep: {name} must be positive, got {value}")
        if not (0 < self.check_fraction <= 1):
            raise InputError(f"sleep: check_fraction must lie in (0, 1], got "
                             f"{self.check_fraction}")
        if self.wake_speed < self.speed:
            raise InputError(f"sleep: wake_speed ({self.wake_speed} m/s) must not be below "
                             f"speed ({self.speed} m/s): a quiet neighbour would wake a sleeper")

    def steps(self, dt: float) -> tuple[int, int]:
        """``(hold_steps, check_steps)`` at the time step ``dt`` (s)."""
        hold = max(1, int(math.ceil(self.hold_time / dt - 1e-9)))
        return hold, max(1, int(round(self.check_fraction * hold)))


@numba.njit(cache=True, inline="always")
def _in_range(x, radius, pre, i, j, k):
    """Is candidate pair k = (i, j) within its contact range (the pair loop's own test)?"""
    dx = x[j, 0] - x[i, 0]
    dy = x[j, 1] - x[i, 1]
    dz = x[j, 2] - x[i, 2]
    d2 = dx * dx + dy * dy + dz * dz
    cut = radius[i] + radius[j] + pre[k, 1]
    return d2 > 0.0 and d2 <= cut * cut


@numba.njit(cache=True, inline="always")
def _moving(v, w, radius, a, speed):
    """Does sphere ``a`` move faster than ``speed`` (m/s), by ``|v|`` or by ``R|ω|``?"""
    s2 = speed * speed
    v2 = v[a, 0] * v[a, 0] + v[a, 1] * v[a, 1] + v[a, 2] * v[a, 2]
    w2 = w[a, 0] * w[a, 0] + w[a, 1] * w[a, 1] + w[a, 2] * w[a, 2]
    return v2 > s2 or radius[a] * radius[a] * w2 > s2


@numba.njit(cache=True, inline="always")
def _wall_moving(w_motion, e):
    """Does wall element ``e`` move (any velocity or spin in its motion row)?"""
    for h in range(6):
        if w_motion[e, h] != 0.0:
            return True
    return False


@numba.njit(cache=True)
def fall_asleep(x, v, w, acc, alpha, radius, active, fixed, asleep, quiet, hold_steps,
                wake_speed, pi, pj, pre, w_start, w_elem, w_kind, w_params, w_pre, w_motion,
                cand):
    """Put to sleep the spheres that the rule allows (module docstring); returns how many.

    ``cand`` (N, int8) is scratch. ``quiet`` counts each sphere's quiet steps (the gather
    keeps it), ``hold_steps`` is the hold in steps, ``w_pre[:, 1]`` each wall candidate's
    reach (:func:`~demcal.dem.forces.wall_prepare`).
    """
    n = x.shape[0]
    any_cand = False
    for i in range(n):
        c = active[i] and not fixed[i] and not asleep[i] and quiet[i] >= hold_steps
        cand[i] = 1 if c else 0
        any_cand = any_cand or c
    if not any_cand:
        return 0
    # walls: a moving wall in range strikes a candidate off; any wall in range supports it
    support = np.zeros_like(cand)
    for i in range(n):
        if not cand[i]:
            continue
        for q in range(w_start[i], w_start[i + 1]):
            e = w_elem[q]
            dist, _, _, _ = wall_distance(w_kind[e], w_params[e], x[i, 0], x[i, 1], x[i, 2])
            if wall_in_range(w_pre[q, 1], radius[i], dist):
                if _wall_moving(w_motion, e):
                    cand[i] = 0
                    break
                support[i] = 1
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        if (cand[i] or cand[j]) and _in_range(x, radius, pre, i, j, k):
            support[i] = 1
            support[j] = 1
    for i in range(n):
        if cand[i] and not support[i]:
            cand[i] = 0
    # strike off the candidates touching an awake sphere that would wake them at once; the
    # struck-off are quiet (slower than speed < wake_speed), so they strike off no others
    strike = np.zeros_like(cand)
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        if cand[i] == cand[j]:
            continue
        c = i if cand[i] else j
        a = j if cand[i] else i               # the one that is not a candidate
        if asleep[a] or fixed[a] or not active[a]:
            continue
        if _moving(v, w, radius, a, wake_speed) and _in_range(x, radius, pre, i, j, k):
            strike[c] = 1
    count = 0
    for i in range(n):
        if cand[i] and not strike[i]:
            asleep[i] = 1
            for h in range(3):
                v[i, h] = 0.0
                w[i, h] = 0.0
                acc[i, h] = 0.0
                alpha[i, h] = 0.0
            count += 1
    return count


@numba.njit(cache=True)
def wake_up(x, radius, asleep, quiet, wake, pi, pj, pre):
    """Wake the sleepers flagged in ``wake`` and the sleepers touching them; returns how many.

    The force loops flag a sleeper (``wake[s] = 1``) when an awake sphere or a moving wall
    disturbs it (module docstring); here its sleeping neighbours in contact range are
    woken with it (one level: they then see their own neighbours as awake spheres and
    wake them in turn if those move). Clears ``wake`` and the woken spheres' quiet counts.
    """
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        if (wake[i] == 1) != (wake[j] == 1):
            b = j if wake[i] == 1 else i
            if asleep[b] and wake[b] == 0 and _in_range(x, radius, pre, i, j, k):
                wake[b] = 2
    count = 0
    for i in range(x.shape[0]):
        if wake[i]:
            if asleep[i]:
                count += 1
            asleep[i] = 0
            quiet[i] = 0
            wake[i] = 0
    return count
