"""The run of a test: a particle factory, the stepping loop with its events, the settled rule.

One engine run from the first batch to the end, so that every contact keeps its spring
history. :class:`RunLoop` advances the engine from event to event (a trajectory frame,
a settled check, a progress update, and the test's own events: the next feed batch, the
end of a phase), keeps the particle-step and wall-time accounts, and writes the frames;
:class:`Feeder` inserts the factory's batches; :class:`SettledCriterion` says when the bed
is still. A test's pour (the funnel's, the cylinder's fill and lift) is its loop of
:meth:`RunLoop.advance` calls and what it does at each event.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from demcal.scenes.packing import Frustum, pack_in_funnel


@dataclass(kw_only=True)
class RunOutcome:
    """What the DEM part of a test produced (before measuring): the spheres left at the
    end and the run's accounts. A test subclasses it with its own figures."""

    position: np.ndarray          # (M, 3) spheres left at the end, m
    radius: np.ndarray            # (M,)
    n_particles: int              # all spheres of the run (inserted or packed)
    n_inserted: int               # how many got in (a factory may stop short)
    n_removed: int                # left the box (fell off the base)
    steps: int
    dt: float
    simulated_time_s: float
    stopped_because: str          # "settled" or "t_end"
    settled_since: float | None
    engine_wall_time_s: float
    particle_steps: int           # Σ over steps of the spheres in the run
    kinetic_energy_history: list  # (t, mean kinetic energy per sphere) of every settled check
    warnings: list
    #: the engine's wall time by phase (Simulation.timings, insertion included), s
    engine_profile_s: dict = field(default_factory=dict)
    #: what sleeping did (Simulation.sleep_summary: the rule, or None when off, and the
    #: fraction of particle-steps the sleepers saved)
    sleep: dict | None = None


class SettledCriterion:
    """``stop_when`` for :meth:`Simulation.run`: true once the mean kinetic energy per
    particle has stayed below ``threshold`` (J) for ``hold_time`` (s).

    The clock of the quiet interval starts at the first check below the threshold and
    restarts whenever a check is above it; ``settled_since`` keeps its start.

    ``z_floor`` (m): count only the spheres whose centre lies at or above it (the base's
    top face, z = 0: spheres that fell past the rim, on their way to the drop-out depth
    or hanging under the edge, no longer hold the heap's stop back); None: all spheres.
    ``scope`` names the choice ("all" or "base") in the records.
    """

    def __init__(self, threshold: float, hold_time: float, z_floor: float | None = None):
        self.threshold = threshold
        self.hold_time = hold_time
        self.z_floor = z_floor
        self.scope = "all" if z_floor is None else "base"
        self.settled_since: float | None = None
        self.history: list[tuple[float, float]] = []  # (t, mean kinetic energy per particle)

    def __call__(self, sim) -> bool:
        if self.z_floor is None:
            n = max(int(sim.n_particles), 1)
            ke = float(sim.kinetic_energy()) / n
        else:
            n = max(int(np.count_nonzero(sim.positions[:, 2] >= self.z_floor)), 1)
            ke = float(sim.kinetic_energy(z_min=self.z_floor)) / n
        t = float(sim.time)
        self.history.append((t, ke))
        if ke >= self.threshold or not math.isfinite(ke):
            self.settled_since = None
            return False
        if self.settled_since is None:
            self.settled_since = t
        return t - self.settled_since >= self.hold_time - 1e-12


@dataclass(kw_only=True)
class SettleSnapshot:
    """The bed as a settle stop with hold ``hold_s`` would have left it (one settle probe)."""

    hold_s: float                 # the probe's hold time, s
    scope: str                    # the criterion's spheres: "all", or "base" (above z = 0)
    time_s: float                 # when the stop would have come, s
    settled_since_s: float        # start of the quiet interval it would have ended, s
    position: np.ndarray          # (M, 3) the spheres then, m
    radius: np.ndarray            # (M,)
    steps: int                    # engine steps to then
    particle_steps: int           # particle-steps to then
    engine_wall_time_s: float     # engine wall time to then, s


class SettleProbes:
    """Snapshots of the bed at the moments a :class:`SettledCriterion` with each of
    ``holds`` (s) would have stopped the run, taken while the run goes on.

    A stop only ends the stepping, so what a probe keeps is, bit for bit, the state a run
    stopped by that hold ends with. A probe fires once: a later burst that restarts the
    quiet clock does not undo a stop that would already have happened.
    """

    def __init__(self, holds):
        self.holds = sorted(float(h) for h in holds)
        self.snapshots: list[SettleSnapshot] = []
        self._done: dict[str, int] = {}       # probes fired, per criterion scope

    def __call__(self, crit: "SettledCriterion", sim, loop: "RunLoop") -> None:
        if crit.settled_since is None:
            return
        t = float(sim.time)
        while self._done.get(crit.scope, 0) < len(self.holds):
            hold = self.holds[self._done.get(crit.scope, 0)]
            if t - crit.settled_since < hold - 1e-12:
                return
            self.snapshots.append(SettleSnapshot(
                hold_s=hold, scope=crit.scope, time_s=t, settled_since_s=float(crit.settled_since),
                position=sim.positions.copy(), radius=sim.radii.copy(), steps=int(sim.step_count),
                particle_steps=int(loop.particle_steps), engine_wall_time_s=float(loop.engine_wall)))
            self._done[crit.scope] = self._done.get(crit.scope, 0) + 1


class Feeder:
    """A particle factory: batches of the run's spheres (``radii``, drawn once from the
    seed) packed at free places of ``zone`` with the run's generator ``rng`` and inserted
    into the running engine, skipping a sphere that would overlap.

    ``gid`` maps an engine id to the sphere's index in ``radii`` (for the frames: a sphere
    keeps its column from insertion to removal); ``placed`` marks the spheres in.
    """

    def __init__(self, radii: np.ndarray, zone: Frustum, rng: np.random.Generator, batch: int,
                 material: str):
        self.radii, self.zone, self.rng, self.batch, self.material = radii, zone, rng, batch, material
        self.gid = np.full(radii.size, -1, np.int64)
        self.placed = np.zeros(radii.size, bool)

    def first_batch(self) -> np.ndarray:
        """Centres (m) of the first batch, packed into the empty zone."""
        return pack_in_funnel(self.radii[: self.batch], self.zone, self.rng, z_max=self.zone.z_top,
                              order="random")

    def started(self, n: int) -> None:
        """The engine was built with the first ``n`` spheres (ids 0..n-1)."""
        self.gid[:n] = np.arange(n)
        self.placed[:n] = True

    @property
    def done(self) -> bool:
        return bool(self.placed.all())

    @property
    def n_placed(self) -> int:
        return int(self.placed.sum())

    def feed(self, sim) -> None:
        """Insert the next batch at free places of the zone among the engine's spheres."""
        new = np.flatnonzero(~self.placed)[: self.batch]
        pos = pack_in_funnel(self.radii[new], self.zone, self.rng, z_max=self.zone.z_top,
                             obstacles=(sim.positions, sim.radii), order="random")
        if len(pos):
            ids = sim.insert(pos, self.radii[new[: len(pos)]], self.material, on_overlap="skip")
            ok = ids >= 0
            self.gid[ids[ok]] = new[: len(pos)][ok]
            self.placed[new[: len(pos)][ok]] = True


class _Progress:
    """A rich bar over simulated time: the phase, particles, kinetic energy, ETA."""

    def __init__(self, title: str, t_end: float):
        from rich.progress import (BarColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        self.progress = Progress(
            TextColumn(f"[bold]{title}"), TextColumn("{task.fields[phase]}"), BarColumn(),
            TextColumn("t = {task.fields[t]:.3f} s"), TextColumn("{task.fields[n]} particles"),
            TextColumn("KE {task.fields[ke]:.3g} J"), TimeElapsedColumn(), TextColumn("ETA"),
            TimeRemainingColumn())
        self.task = self.progress.add_task("run", total=t_end, t=0.0, n=0, ke=0.0, phase="")
        self.progress.start()

    def update(self, t: float, n: int, ke: float, phase: str) -> None:
        self.progress.update(self.task, completed=t, t=t, n=n, ke=ke, phase=phase)

    def close(self) -> None:
        self.progress.stop()


class RunLoop:
    """The stepping of one test run, from event to event (a context manager: the bar and
    the trajectory are closed whatever happens).

    Events, in steps of ``dt``: the end (``run.t_end``), a trajectory frame every
    ``run.output_every`` (when ``out_dir`` is given), a settled check every
    ``run.check_every``, the bar every 10 ms of simulated time (with ``progress``), and the
    test's own (the ``extra`` steps of :meth:`advance`). Frames hold all ``n_all`` spheres
    of the run (NaN before insertion and after removal), by ``gid`` (engine id → sphere).
    """

    def __init__(self, sim, cfg, dt: float, *, n_all: int, gid: np.ndarray, radii: np.ndarray,
                 out_dir=None, progress: bool = False, title: str = "run"):
        from demcal.dem.io import TrajectoryWriter

        rc = cfg.run
        self.sim, self.dt, self.n_all, self.gid = sim, dt, n_all, gid
        self.end_step = int(math.ceil(rc.t_end / dt - 1e-9))
        self.out_steps = (self.steps_of(rc.output_every)
                          if (rc.output_every is not None and out_dir is not None) else None)
        self.check_steps = self.steps_of(rc.check_every)
        self.bar_steps = self.steps_of(0.01)  # the bar moves every 10 ms of simulated time
        self.writer = TrajectoryWriter(out_dir, radii) if self.out_steps else None
        self.bar = _Progress(title, rc.t_end) if progress else None
        self.particle_steps = 0
        self.engine_wall = 0.0
        self.phase = ""

    def steps_of(self, t: float) -> int:
        """A duration (s) in whole steps, at least one."""
        return max(1, int(round(t / self.dt)))

    def next_event(self, every: int | None) -> int:
        """The next multiple of ``every`` after the current step (the end when None)."""
        step = self.sim.step_count
        return (step // every + 1) * every if every else self.end_step

    @property
    def running(self) -> bool:
        return self.sim.step_count < self.end_step

    def advance(self, *extra: int) -> int:
        """Run the engine to the next event (``extra``: the test's own event steps); write a
        frame or move the bar when due. Returns the step reached."""
        sim = self.sim
        nxt = min(self.end_step, self.next_event(self.out_steps), self.next_event(self.check_steps),
                  self.next_event(self.bar_steps if self.bar is not None else None), *extra)
        n_before = sim.n_particles
        rr = sim.run(nxt * self.dt)
        self.engine_wall += rr.wall_time_s
        self.particle_steps += rr.steps * (n_before + sim.n_particles) // 2
        step = sim.step_count
        if self.writer is not None and (step % self.out_steps == 0 or step >= self.end_step):
            self.frame()
        if self.bar is not None:
            self.bar.update(sim.time, sim.n_particles, sim.kinetic_energy(), self.phase)
        return step

    def is_check(self, step: int) -> bool:
        return step % self.check_steps == 0

    def frame(self) -> None:
        """Append the current state of every sphere to the trajectory."""
        sim, fx, fv, fw = self.sim, *(np.full((self.n_all, 3), np.nan) for _ in range(3))
        idx = self.gid[np.flatnonzero(sim.active)]
        fx[idx], fv[idx], fw[idx] = sim.positions, sim.velocities, sim.angular_velocities
        self.writer.append(sim.time, fx, fv, fw)

    def last_frame(self) -> None:
        """A frame of the final state when the run stops between frames."""
        if self.writer is not None and self.sim.step_count % self.out_steps != 0:
            self.frame()

    def __enter__(self) -> "RunLoop":
        if self.writer is not None:
            self.frame()
        return self

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.close()
        if self.writer is not None:
            self.writer.close()
