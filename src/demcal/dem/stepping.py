"""Stepping: the velocity-Verlet step, the neighbour rebuild and the run loop.

One job: advance a :class:`~demcal.dem.simulation.Simulation` in time. One step is

1. :func:`~demcal.dem.integrate.drift` — half kick and drift, plus the run's watch values;
2. a neighbour rebuild when a particle has moved more than half the skin (or one left);
3. kinematic walls moved to the new time (:mod:`demcal.dem.motion`), a rebuild when one
   has moved more than half the skin since the last;
4. :func:`~demcal.dem.forces.pair_forces` — every candidate pair once;
5. :func:`~demcal.dem.forces.gather` — per-particle sums, walls, gravity, second half kick.

:meth:`Stepping.run` loops over steps to a time, writing frames, checkpoints and the
progress bar and stopping on ``stop_when``; the blow-up guard (non-finite state, a particle
past the speed limit) raises :class:`~demcal.errors.SimulationError`. All kernels are
deterministic (no atomics, fixed summation order), so a run restarted from a checkpoint
continues bit for bit as the uninterrupted run.
"""

from __future__ import annotations

import contextlib
import math
import time as _time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numba
import numpy as np

from demcal.dem import io as dem_io
from demcal.dem.forces import WALL_CONSTANTS
from demcal.dem.integrate import drift
from demcal.dem.neighbors import build_pairs, build_wall_pairs, grid_for
from demcal.dem.pair_blocks import COLOURS
from demcal.dem.sleep import fall_asleep, wake_up
from demcal.dem.state import _PARTICLE_ARRAYS, PARALLEL_MIN_PARTICLES, PHASES
from demcal.errors import InputError, SimulationError

#: With cell ordering, the particles are re-sorted at every SORT_EVERY-th neighbour rebuild.
SORT_EVERY = 20


@dataclass
class RunResult:
    """What :meth:`Simulation.run` did."""

    steps: int
    simulated_time_s: float
    wall_time_s: float
    stopped_because: str                     # "t_end" or "stop_when"
    n_particles: int
    n_removed: int
    #: This run's wall time split by phase, s (see :data:`PHASES`); "other" is the rest
    #: (the Python step loop, output, checkpoints, progress, ``stop_when``).
    timings_s: dict[str, float] = field(default_factory=dict)


class Stepping:
    """Time stepping of a :class:`~demcal.dem.simulation.Simulation` (a part of it)."""

    # ------------------------------------------------------------------ kernels
    @contextlib.contextmanager
    def _threads(self, threads: int | None):
        """Run the kernels on ``threads`` numba threads (None: all from 4000 particles, else 1)."""
        old = numba.get_num_threads()
        if threads is None:
            threads = old if self._x.shape[0] >= PARALLEL_MIN_PARTICLES else 1
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        try:
            yield
        finally:
            numba.set_num_threads(old)

    def _sort_particles(self, lo, size, dims) -> None:
        """Permute the particles into cell order, carrying the pair lists and history along."""
        n = self._x.shape[0]
        cell = np.floor((self._x - lo) / size).astype(np.int64)
        cell = np.clip(cell, 0, dims - 1)
        # slabs across the axis whose most crowded slab holds the fewest particles first: a
        # sphere's partners then lie within about two slabs' population of it in index,
        # which sets the pair loop's block size (pair_blocks; a flat heap sliced
        # horizontally would put ~5000 spheres in a slab, sliced vertically ~400)
        act = cell[self._active]
        crowd = [np.bincount(act[:, a], minlength=1).max() if len(act) else 0 for a in range(3)]
        a, b, c = np.argsort(crowd, kind="stable")
        key = (cell[:, a] * dims[b] + cell[:, b]) * dims[c] + cell[:, c]
        key[~self._active] = np.iinfo(np.int64).max     # removed particles last
        perm = np.argsort(key, kind="stable")           # new slot s holds old particle perm[s]
        if np.array_equal(perm, np.arange(n)):
            return
        inv = np.empty(n, np.int64)
        inv[perm] = np.arange(n)
        for name in _PARTICLE_ARRAYS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[perm]))
        # pairs: rename, keep i < j (a swap reverses both springs), re-sort into CSR by i
        a, b = inv[self._pi], inv[self._pj]
        hist = self._hist.copy()
        swap = a > b
        a[swap], b[swap] = b[swap], a[swap]
        hist[swap] *= self._hist_flip
        order = np.lexsort((b, a))
        self._pi, self._pj, self._hist = a[order], b[order], hist[order]
        self._pre = self._pre[order]
        self._start = np.concatenate(([0], np.cumsum(np.bincount(self._pi, minlength=n))))
        # wall pairs: CSR by owner particle
        owner = inv[np.repeat(np.arange(n), np.diff(self._wstart))]
        order = np.argsort(owner, kind="stable")
        self._welem, self._whist = self._welem[order], self._whist[order]
        self._wstart = np.concatenate(([0], np.cumsum(np.bincount(owner, minlength=n))))

    def _rebuild(self) -> None:
        lo, size, dims = grid_for(self._x, self._active, self._cell_min,
                                  max(64, 4 * self._x.shape[0]))
        if self.cell_order and self.n_rebuilds % SORT_EVERY == 0:
            self._sort_particles(lo, size, dims)
        self._build_pair_list(lo, size, dims)
        wa = self._wa
        self._wstart, self._welem, self._whist = build_wall_pairs(
            self._x, self._radius, self._active, wa.kind, wa.params, wa.bounds, self._reach,
            self._wstart, self._welem, self._whist, lo, size, dims)
        self._prepare_walls()
        self._x_ref = self._x.copy()
        if self._motions is not None:
            self._motions.mark_rebuilt()
        self.n_rebuilds += 1

    def _prepare_walls(self) -> None:
        """The wall candidates' owners and per-candidate constants (``forces.wall_prepare``)."""
        self._wowner = np.flatnonzero(np.diff(self._wstart))
        self._wpre = self._kernels.wall_prepare(
            self._wstart, self._welem, self._wa.material, self._radius, self._mat, self._table,
            self._models, np.empty((len(self._welem), WALL_CONSTANTS)))

    def _build_pair_list(self, lo, size, dims) -> None:
        """Candidate pairs (history and constants carried over) and their block schedule."""
        start, pi, pj, hist, pre = build_pairs(self._x, self._radius, self._active, lo, size,
                                               dims, self._reach, self._start, self._pj,
                                               self._hist, self._pre)
        self._start, self._pi, self._pj, self._hist = start, pi, pj, hist
        self._pre = self._kernels.pair_prepare(pi, pj, self._radius, self._mass,
                                               self._inertia, self._mat, self._table,
                                               self._models, pre)
        self._new_pair_results(len(pi))

    def _forces(self, first: bool = False, drift_next: bool = False):
        dt_hist = 0.0 if first else self.dt
        kick = 0.0 if first else 0.5 * self.dt
        k = self._kernels
        rule = self.sleep
        sleep_on = rule is not None
        wake_speed = rule.wake_speed if sleep_on else 0.0
        t0 = _time.perf_counter()
        k.pair_forces(self._x, self._v, self._w, self._radius, self._mass, self._mat,
                      self._table, self._start, self._pi, self._pj, self._block, COLOURS,
                      self._spill, self._pre, self._hist, self._pacc, self._pout,
                      self._models, dt_hist, self._asleep, self._wake, sleep_on, wake_speed)
        t1 = _time.perf_counter()
        wa = self._wa
        if len(self._wowner):
            k.wall_forces(self._x, self._v, self._w, self._radius, self._mass, self._inertia,
                          self._mat, self._active, self._table, self._pacc, self._wowner,
                          self._wstart, self._welem, self._whist, wa.kind, wa.params,
                          wa.material, wa.wall, self._wpre, wa.motion, self._models, dt_hist,
                          self._asleep, self._wake, sleep_on, self.skin)
        *stats, n_wake, n_asleep, n_active = k.gather(
            self._x, self._v, self._w, self._acc, self._alpha, self._radius, self._mass,
            self._inertia, self._fixed, self._active, self.gravity, self._pacc, dt_hist, kick,
            drift_next, self._x_ref, self._domain_lo, self._domain_hi, self._asleep,
            self._quiet, self._wake, sleep_on, rule.speed if sleep_on else 0.0)
        t2 = _time.perf_counter()
        self.timings["pair_forces"] += t1 - t0
        self.timings["gather"] += t2 - t1
        c = self.sleep_counts
        if not first:
            c["particle_steps"] += n_active
            c["asleep_particle_steps"] += n_asleep
        if n_wake:
            c["woke"] += wake_up(self._x, self._radius, self._asleep, self._quiet, self._wake,
                                 self._pi, self._pj, self._pre)
            self.timings["gather"] += _time.perf_counter() - t2
        return tuple(stats)

    def _sleep_check_due(self, step: int) -> bool:
        """Is the falling-asleep check made after step number ``step``? (Never when off.)"""
        return self.sleep is not None and step % self.sleep.steps(self.dt)[1] == 0

    def _fall_asleep(self) -> None:
        """Put the spheres to sleep that the rule allows (:func:`demcal.dem.sleep.fall_asleep`)."""
        t0 = _time.perf_counter()
        wa = self._wa
        self.sleep_counts["fell_asleep"] += fall_asleep(
            self._x, self._v, self._w, self._acc, self._alpha, self._radius, self._active,
            self._fixed, self._asleep, self._quiet, self.sleep.steps(self.dt)[0],
            self.sleep.wake_speed, self._pi,
            self._pj, self._pre, self._wstart, self._welem, wa.kind, wa.params, self._wpre,
            wa.motion, np.empty(self._x.shape[0], np.int8))
        self.timings["gather"] += _time.perf_counter() - t0

    def _blowup(self, what: str) -> SimulationError:
        m = self.materials[int(self._mat[0])]
        where = (f"; last checkpoint kept at {self.last_checkpoint}" if self.last_checkpoint
                 else "")
        return SimulationError(
            f"simulation blew up at t = {self.time:.6g} s (step {self.step_count}): {what}; "
            f"the time step dt = {self.dt:.3g} s is likely too large for the shear modulus "
            f"G = {m.shear_modulus:.3g} Pa (Rayleigh step {self.rayleigh_time_step:.3g} s) "
            f"or particles start deeply overlapping{where}")

    def _step(self, fuse_next: bool = False) -> None:
        """One velocity-Verlet step.

        With ``fuse_next`` the force loop also does the next step's half kick and drift
        (bit-identical, one parallel loop fewer); the state then sits between steps until
        the next call, so the run loop only fuses when nothing looks at it in between.
        """
        if self._pending is not None:
            d2, v2, n_bad, n_out = self._pending
            self._pending = None
        else:
            t0 = _time.perf_counter()
            d2, v2, n_bad, n_out = drift(self._x, self._v, self._w, self._acc, self._alpha,
                                         self._x_ref, self._fixed, self._active, self.dt,
                                         self._domain_lo, self._domain_hi)
            self.timings["drift"] += _time.perf_counter() - t0
        self.step_count += 1
        if self._motions is not None:
            # kinematic walls to where they are at the new time (docs/engine.md)
            self._motions.update(self.time, self.dt)
        if n_bad:
            raise self._blowup(f"{n_bad} particle(s) with non-finite position or velocity")
        if v2 > self.speed_limit**2:
            raise self._blowup(
                f"a particle reached {math.sqrt(v2):.3g} m/s (limit {self.speed_limit:.3g} m/s)")
        rebuild = d2 > (0.5 * self.skin) ** 2
        if self._motions is not None and self._motions.moved_since_rebuild() > 0.5 * self.skin:
            rebuild = True   # a particle and a wall each within half the skin: none missed
        if n_out:
            self._remove_outside()
            rebuild = True
        if rebuild:
            t0 = _time.perf_counter()
            self._rebuild()
            self.timings["rebuild"] += _time.perf_counter() - t0
        stats = self._forces(drift_next=fuse_next)
        if fuse_next:
            self._pending = stats
        elif self._sleep_check_due(self.step_count):
            # only on a step not fused with the next (the run loop sees to it): a sphere
            # put to sleep must not have drifted on already
            self._fall_asleep()

    # ------------------------------------------------------------------ running
    def run(self, t_end: float, *, output_every: float | None = None, out_dir=None,
            progress: bool = False, stop_when: Callable[[Stepping], bool] | None = None,
            check_every: float | None = None, checkpoint_every: float | None = None,
            vtu: bool = True, threads: int | None = None) -> RunResult:
        """Advance to the simulated time ``t_end`` (absolute, s).

        ``out_dir`` gets ``trajectory.npz`` (frames every ``output_every`` s, default
        (t_end - t)/100), ``vtk/``, ``result.json`` and, with ``checkpoint_every``,
        ``checkpoint.npz`` (rewritten atomically; kept when the run blows up).
        ``stop_when(sim)`` is called every ``check_every`` s (default output_every) and
        stops the run when it returns True. ``progress`` shows a rich progress bar.
        ``threads``: numba threads for the kernels (default: all for 4000 particles or
        more, else 1, since starting a parallel loop costs more than a small system's step).
        """
        t0_wall = _time.perf_counter()
        timings0 = dict(self.timings)
        threads_ctx = self._threads(threads)
        threads_ctx.__enter__()
        n_end = int(math.ceil(t_end / self.dt - 1e-9))
        n_start = self.step_count
        if n_end < n_start:
            raise InputError(f"t_end = {t_end} s is before the current time {self.time} s")
        span = max(n_end - n_start, 1)
        if output_every is None:
            out_steps = max(1, span // 100)
        else:
            if not output_every > 0:
                raise InputError(f"output_every must be positive, got {output_every}")
            out_steps = max(1, int(round(output_every / self.dt)))
        check_steps = (out_steps if check_every is None
                       else max(1, int(round(check_every / self.dt))))
        ckpt_steps = (None if checkpoint_every is None
                      else max(1, int(round(checkpoint_every / self.dt))))
        writer = None
        out_path = None
        if out_dir is not None:
            out_path = Path(out_dir)
            out_path.mkdir(parents=True, exist_ok=True)
            writer = dem_io.TrajectoryWriter(out_path, self._original(self._radius), vtu=vtu)
            writer.append(self.time, *self._frame())
        stopped = "t_end"
        bar = _Progress(self, n_start, n_end) if progress else None
        try:
            while self.step_count < n_end:
                k = self.step_count + 1 - n_start         # this step's number in the run
                observed = (self.step_count + 1 == n_end
                            or (writer is not None and k % out_steps == 0)
                            or (ckpt_steps is not None and k % ckpt_steps == 0)
                            or (stop_when is not None and k % check_steps == 0)
                            or self._sleep_check_due(self.step_count + 1))
                self._step(fuse_next=not observed)
                if writer is not None and (k % out_steps == 0 or self.step_count == n_end):
                    writer.append(self.time, *self._frame())
                if ckpt_steps and k % ckpt_steps == 0 and out_path is not None:
                    self.save_checkpoint(out_path / "checkpoint.npz")
                if bar is not None:
                    bar.update()
                if stop_when is not None and k % check_steps == 0 and stop_when(self):
                    stopped = "stop_when"
                    if writer is not None and k % out_steps != 0:
                        writer.append(self.time, *self._frame())
                    break
        finally:
            threads_ctx.__exit__(None, None, None)
            if bar is not None:
                bar.close()
            if writer is not None:
                writer.close()
        wall = _time.perf_counter() - t0_wall
        split = {k: self.timings[k] - timings0[k] for k in PHASES}
        split["other"] = max(wall - sum(split.values()), 0.0)
        result = RunResult(steps=self.step_count - n_start, simulated_time_s=self.time,
                           wall_time_s=wall, stopped_because=stopped,
                           n_particles=self.n_particles, n_removed=self.n_removed,
                           timings_s=split)
        if out_path is not None:
            info = asdict(result)
            info.update(dt=self.dt, rolling_model=self.rolling_model,
                        contact=asdict(self.contact),
                        rayleigh_time_step=self.rayleigh_time_step,
                        total_steps=self.step_count, neighbor_rebuilds=self.n_rebuilds,
                        kinetic_energy_j=self.kinetic_energy(),
                        contact_time_note=self.contact_time_note)
            dem_io.write_result_json(out_path / "result.json", info)
        return result


class _Progress:
    """A rich progress bar: simulated time, particles, kinetic energy, ETA."""

    def __init__(self, sim: Stepping, n_start: int, n_end: int):
        from rich.progress import (BarColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)
        self.sim = sim
        self.n_start = n_start
        self.progress = Progress(
            TextColumn("[bold]DEM"), BarColumn(),
            TextColumn("t = {task.fields[t]:.4g} s"),
            TextColumn("{task.fields[n]} particles"),
            TextColumn("KE {task.fields[ke]:.3g} J"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            transient=False)
        self.task = self.progress.add_task("run", total=n_end - n_start, t=sim.time,
                                           n=sim.n_particles, ke=sim.kinetic_energy())
        self.progress.start()
        self._last = _time.perf_counter()

    def update(self) -> None:
        now = _time.perf_counter()
        if now - self._last < 0.25:
            return
        self._last = now
        s = self.sim
        self.progress.update(self.task, completed=s.step_count - self.n_start, t=s.time,
                             n=s.n_particles, ke=s.kinetic_energy())

    def close(self) -> None:
        s = self.sim
        self.progress.update(self.task, completed=s.step_count - self.n_start, t=s.time,
                             n=s.n_particles, ke=s.kinetic_energy())
        self.progress.stop()
