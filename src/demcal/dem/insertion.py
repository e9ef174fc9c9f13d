"""Insertion and removal: spheres added to a running simulation, and those that leave the box.

One job: change which particles are in a :class:`~demcal.dem.simulation.Simulation`.
:meth:`Insertion.insert` (a particle factory's insertion) checks the new spheres (their
place, materials and Rayleigh step), grows the state arrays geometrically when they are full
and rebuilds the neighbour lists once; nothing of the particles already in the run changes.
:meth:`Insertion._remove_outside` marks the particles that left the domain box inactive
(their ids stay; they are counted in ``n_removed``).
"""

from __future__ import annotations

import math
import time as _time

import numpy as np

from demcal.dem import slots
from demcal.dem.placement import placement_problems
from demcal.dem.state import _PARTICLE_ARRAYS, PARALLEL_MIN_PARTICLES, _vec_array
from demcal.errors import InputError

#: Growth factor of the state arrays when :meth:`Simulation.insert` needs room.
GROWTH = 1.5


class Insertion:
    """Insertion into and removal from a :class:`~demcal.dem.simulation.Simulation` (a part of it)."""

    def _remove_outside(self) -> None:
        x = self._x
        out = self._active & np.any((x < self._domain_lo) | (x > self._domain_hi), axis=1)
        self._active[out] = False
        self.n_removed += int(out.sum())

    # ------------------------------------------------------------------ insertion
    def insert(self, position, radius, material, velocity=None, angular_velocity=None, *,
               on_overlap: str = "error") -> np.ndarray:
        """Add spheres to the running simulation (a particle factory's insertion).

        Parameters
        ----------
        position : (K, 3) or (3,) centres, m.
        radius : (K,) or one radius, m.
        material : one material name for all, or K names.
        velocity, angular_velocity : (K, 3) or (3,), m/s and rad/s (default 0).
        on_overlap : "error" (default) or "skip"
            What to do with a sphere that does not fit (outside the domain box, behind a
            plane wall, overlapping a wall or a sphere by more than ``overlap_tolerance``;
            see :mod:`demcal.dem.placement`): a one-line :class:`InputError` naming it, or
            leave it out.

        Returns
        -------
        (K,) int64: the new particles' ids (``n_ids`` onwards, in the order given), -1 for
        a skipped sphere.

        Nothing of the particles already in the run changes: positions, velocities, contact
        histories, the time step. The state arrays grow geometrically (by ``GROWTH``) when
        they are full, and the neighbour lists are rebuilt once. A new sphere starts with
        the acceleration of gravity (it touches nothing beyond the tolerance, so its first
        half kick is that of free flight). Its radius must keep the time step within its
        Rayleigh step, and its material needs interaction pairs with everything it can touch.
        """
        if self._pending is not None:
            raise RuntimeError("insert() between the halves of a fused step")
        t0 = _time.perf_counter()
        try:
            return self._insert(position, radius, material, velocity, angular_velocity,
                                on_overlap)
        finally:
            self.timings["insert"] += _time.perf_counter() - t0

    def _insert(self, position, radius, material, velocity, angular_velocity,
                on_overlap) -> np.ndarray:
        if on_overlap not in ("error", "skip"):
            raise InputError(f"on_overlap must be 'error' or 'skip', got {on_overlap!r}")
        pos = np.array(position, dtype=np.float64)
        if pos.ndim == 1:
            pos = pos.reshape(1, -1)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise InputError(f"insert: position must have shape (K, 3), got {pos.shape}")
        k = pos.shape[0]
        out = np.full(k, -1, np.int64)
        if k == 0:
            return out
        if not np.all(np.isfinite(pos)):
            raise InputError("insert: position has non-finite values")
        rad = np.array(radius, dtype=np.float64).reshape(-1)
        if rad.shape == (1,):
            rad = np.full(k, rad[0])
        if rad.shape != (k,):
            raise InputError(f"insert: radius must have {k} values, got {rad.shape[0]}")
        if not np.all(np.isfinite(rad) & (rad > 0)):
            raise InputError("insert: radius must be positive")
        names = [material] * k if isinstance(material, str) else list(material)
        if len(names) != k:
            raise InputError(f"insert: material must be one name or {k} names")
        for nm in set(names):
            if nm not in self._mat_index:
                raise InputError(f"insert: unknown material {nm!r}")
        mat = np.array([self._mat_index[nm] for nm in names], dtype=np.int64)
        vel = _vec_array(velocity, k, "velocity")
        omg = _vec_array(angular_velocity, k, "angular_velocity")
        self._check_new_materials(mat, rad)

        ids = np.arange(self._n_ids, self._n_ids + k)
        act = self._active
        bad = placement_problems(pos, rad, ids, self._wa, self._domain_lo, self._domain_hi,
                                 others=(self._x[act], self._radius[act], self._ids[act]),
                                 tolerance=self.overlap_tolerance)
        if bad and on_overlap == "error":
            more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
            raise InputError(f"insert: {next(iter(bad.values()))}{more}")
        ok = np.ones(k, bool)
        ok[list(bad)] = False
        m = int(ok.sum())
        if m == 0:
            return out
        r_max_old = float(self._radius.max())
        self._grow(self._n_ids + m)
        slot_of = np.empty(self._x.shape[0], np.int64)
        slot_of[self._ids] = np.arange(self._x.shape[0])
        slots = slot_of[self._n_ids:self._n_ids + m]      # free slots hold the next ids
        rho = np.array([mm.density for mm in self.materials])[mat[ok]]
        mass = 4.0 / 3.0 * math.pi * rad[ok] ** 3 * rho
        self._x[slots] = pos[ok]
        self._v[slots] = vel[ok]
        self._w[slots] = omg[ok]
        self._acc[slots] = self.gravity
        self._alpha[slots] = 0.0
        self._radius[slots] = rad[ok]
        self._mass[slots] = mass
        self._inertia[slots] = 0.4 * mass * rad[ok] ** 2
        self._mat[slots] = mat[ok]
        self._fixed[slots] = False
        self._active[slots] = True
        self._asleep[slots] = 0
        self._quiet[slots] = 0
        out[ok] = np.arange(self._n_ids, self._n_ids + m)
        self._n_ids += m
        if float(rad[ok].max()) > r_max_old:
            self._update_reach()                    # a larger sphere reaches further
        if self._cell_order_auto and self._n_ids >= PARALLEL_MIN_PARTICLES:
            self.cell_order = True
        with self._threads(None):
            self._rebuild()
        return out

    def _check_new_materials(self, mat: np.ndarray, rad: np.ndarray) -> None:
        """Inserted spheres need interaction pairs and a Rayleigh step above dt."""
        names = [mm.name for mm in self.materials]
        present = sorted(set(self._mat[self._active].tolist()) | set(self._wa.material.tolist()))
        for a in sorted(set(mat.tolist())):
            for b in sorted(set(present) | set(mat.tolist())):
                if self._table[a, b, slots.C_DEFINED] == 0.0:
                    raise InputError(
                        f"insert: missing interaction pair [{names[a]!r}, {names[b]!r}]")
            ma = self.materials[a]
            t_r = ma.rayleigh_time_step(float(rad[mat == a].min()))
            if self.dt > t_r:
                raise InputError(
                    f"insert: time step dt = {self.dt:.3g} s is above the Rayleigh time step "
                    f"{t_r:.3g} s of the smallest inserted particle")
            self.rayleigh_time_step = min(self.rayleigh_time_step, t_r)

    def _grow(self, need: int) -> None:
        """Make room for ``need`` particles: all per-particle arrays grow by ``GROWTH``.

        New slots are free (inactive, zero radius and mass) with ids beyond all issued ones,
        and have no neighbour-list entries.
        """
        cap = self._x.shape[0]
        if need <= cap:
            return
        new_cap = max(need, int(math.ceil(GROWTH * cap)))
        extra = new_cap - cap
        for name in _PARTICLE_ARRAYS:
            a = getattr(self, name)
            pad = np.zeros((extra,) + a.shape[1:], a.dtype)
            setattr(self, name, np.ascontiguousarray(np.concatenate([a, pad])))
        self._ids[cap:] = np.arange(cap, new_cap)
        self._x_ref = np.concatenate([self._x_ref, np.zeros((extra, 3))])
        self._start = np.concatenate([self._start, np.full(extra, self._start[-1])])
        self._wstart = np.concatenate([self._wstart, np.full(extra, self._wstart[-1])])
