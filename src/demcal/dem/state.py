"""The simulation's state: the particle arrays, the neighbour-list arrays, and what reads them.

One job: hold the state of a :class:`~demcal.dem.simulation.Simulation` in flat arrays
indexed by internal slot (structure of arrays) and show it in the original particle order.
:class:`SimulationState` allocates the arrays (:meth:`~SimulationState._init_common`, used
by the constructor and by :meth:`~demcal.dem.checkpoint.Checkpoints.load_checkpoint`) and
gives the public views (``positions``, ``velocities``, ``angular_velocities``, ``radii``,
``active``, ``time``, ``kinetic_energy``) and the per-pair diagnostic rows. Slot ``s``
holds particle ``_ids[s]``; ids are stable over the run (a particle that leaves the domain
box is marked inactive, not moved), and slots with ids ``>= n_ids`` are free room for
insertions.

Also here: :class:`ParticleSet`, the spheres a simulation starts with.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from demcal.dem import slots
from demcal.dem.forces import (
    ACC_COLUMNS, PAIR_COLUMNS, PAIR_COLUMNS_TORQUE, PAIR_CONSTANTS, WALL_CONSTANTS,
)
from demcal.dem.pair_blocks import COLOURS, SPILL_FRACTION, plan_blocks
from demcal.dem.walls import WallArrays
from demcal.errors import InputError

#: Per-particle state arrays (permuted together when the particles are re-sorted).
_PARTICLE_ARRAYS = ("_x", "_v", "_w", "_acc", "_alpha", "_radius", "_mass", "_inertia",
                    "_mat", "_fixed", "_active", "_ids", "_asleep", "_quiet", "_wake")
#: Below this many particles the kernels run on one thread (parallel start-up costs more).
PARALLEL_MIN_PARTICLES = 4000
#: The phases of a step whose wall time :attr:`Simulation.timings` accumulates: the pair
#: loop, the per-particle gather (walls and the fused kick/drift included), the separate
#: drift of an observed step, the neighbour rebuild (cell sort and wall candidates
#: included) and :meth:`Simulation.insert`.
PHASES = ("pair_forces", "gather", "drift", "rebuild", "insert")


@dataclass
class ParticleSet:
    """Spheres to simulate.

    position (N, 3) m; radius (N,) m; material: one name for all or one per particle;
    velocity, angular_velocity (N, 3) m/s, rad/s (default 0); fixed (N,) bool (default
    False): a fixed particle does not move but pushes the others.
    """

    position: np.ndarray
    radius: np.ndarray
    material: str | Sequence[str]
    velocity: np.ndarray | None = None
    angular_velocity: np.ndarray | None = None
    fixed: np.ndarray | None = None


def _vec_array(a, n: int, what: str) -> np.ndarray:
    if a is None:
        return np.zeros((n, 3))
    arr = np.array(a, dtype=np.float64)
    if arr.shape == (3,) and n != 3:
        arr = np.tile(arr, (n, 1))
    if arr.shape != (n, 3):
        raise InputError(f"particles: {what} must have shape ({n}, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"particles: {what} has non-finite values")
    return np.ascontiguousarray(arr)


class SimulationState:
    """The state arrays of a :class:`~demcal.dem.simulation.Simulation` (a part of it)."""

    def _init_common(self, state, table, wa: WallArrays, *, dt, skin, domain_lo, domain_hi,
                     speed_limit, cell_order, motions=None, sleep=None):
        self._x = state["x"]
        self._v = state["v"]
        self._w = state["w"]
        self._radius = state["radius"]
        self._mass = state["mass"]
        self._inertia = state["inertia"]
        self._mat = state["mat"]
        self._fixed = state["fixed"]
        self._active = state["active"]
        self._ids = state["ids"]
        self.cell_order = cell_order
        n = self._x.shape[0]
        self._acc = state.get("acc", np.zeros((n, 3)))
        self._alpha = state.get("alpha", np.zeros((n, 3)))
        # sleeping spheres (demcal.dem.sleep): who sleeps, each sphere's quiet steps, and
        # the force loops' wake flags (zero between steps)
        self._asleep = state.get("asleep", np.zeros(n, np.uint8))
        self._quiet = state.get("quiet", np.zeros(n, np.int64))
        self._wake = np.zeros(n, np.uint8)
        #: The sleeping rule (:class:`~demcal.dem.sleep.SleepRule`), None: no sphere sleeps.
        self.sleep = sleep
        #: Counts since the start (particle-steps of active spheres, of sleepers; spheres
        #: put to sleep, woken): what sleeping saved (:attr:`sleep_summary`).
        self.sleep_counts = dict.fromkeys(
            ("particle_steps", "asleep_particle_steps", "fell_asleep", "woke"), 0)
        self._table = table
        self._wa = wa
        #: the kinematic walls (:class:`~demcal.dem.motion.WallMotions`), None when all are static
        self._motions = motions
        self.dt = float(dt)
        self.skin = float(skin)
        self._domain_lo = domain_lo
        self._domain_hi = domain_hi
        r_min = float(self._radius.min())
        self.speed_limit = float(speed_limit) if speed_limit else 0.5 * r_min / self.dt
        self.step_count = 0
        self.n_removed = 0
        self.n_rebuilds = 0
        self.last_checkpoint: Path | None = None
        self._kernels = slots.kernels_for(self.registry)
        self._models = self.contact.ids(self.registry)
        self._hist_flip = self.registry.history_flip(self.contact)
        self._rolling_torque = self.registry.get("rolling", self.contact.rolling).contact_torque
        self._n_ids = n               # ids issued; slots with ids >= _n_ids are free room
        self._update_reach()
        # empty neighbour lists
        self._start = np.zeros(n + 1, np.int64)
        self._pi = np.zeros(0, np.int64)
        self._pj = np.zeros(0, np.int64)
        self._hist = np.zeros((0, self.registry.n_history))
        self._pre = np.zeros((0, PAIR_CONSTANTS))
        self._pacc = np.zeros((0, ACC_COLUMNS))     # per-particle pair sums, zero between steps
        self._block = max(n, 1)
        self._spill = np.zeros(0, np.int64)
        self._record = False
        self._pout = np.zeros((0, PAIR_COLUMNS))
        self._wstart = np.zeros(n + 1, np.int64)
        self._welem = np.zeros(0, np.int64)
        self._whist = np.zeros((0, self.registry.n_history))
        self._wpre = np.zeros((0, WALL_CONSTANTS))    # per wall candidate (wall_prepare)
        self._wowner = np.zeros(0, np.int64)          # particles with wall candidates
        self._x_ref = self._x.copy()
        self._pending = None          # drift results of a fused step not yet taken
        #: Wall time spent in each of :data:`PHASES` since this object was made, s.
        self.timings = dict.fromkeys(PHASES, 0.0)

    def _update_reach(self) -> None:
        """Pair reach and cell size from the largest radius in the run.

        The normal sub-model's largest reach beyond touch over the pairs that can occur (R* <= largest radius).
        """
        r_max = float(self._radius.max())
        self.contact_reach = slots.largest_reach(self.registry, self.contact, self._table, r_max)
        self._reach = self.contact_reach + self.skin
        self._cell_min = 2.0 * r_max + self._reach

    def _new_pair_results(self, p: int) -> None:
        """The pair loop's block schedule, zeroed per-particle sums and, when
        :attr:`record_pair_forces` is set, zeroed per-pair rows (:mod:`demcal.dem.forces`)."""
        n = self._x.shape[0]
        self._block, self._spill = plan_blocks(n, self._pi, self._pj, COLOURS, SPILL_FRACTION)
        if self._pacc.shape[0] != n:
            self._pacc = np.zeros((n, ACC_COLUMNS))
        self._zero_rows(p)

    def _zero_rows(self, p: int) -> None:
        """Zeroed diagnostic rows for ``p`` pairs when recording, else none."""
        width = PAIR_COLUMNS_TORQUE if self._rolling_torque else PAIR_COLUMNS
        self._pout = np.zeros((p if self._record else 0, width))

    @property
    def record_pair_forces(self) -> bool:
        """Also record every pair's force and torques at each force evaluation (``_pf``,
        ``_pc``, ``_pa``, ``_pm``: diagnostics and tests; off by default, it costs a row
        write per pair). Rows are zero until the next force evaluation."""
        return self._record

    @record_pair_forces.setter
    def record_pair_forces(self, on: bool) -> None:
        self._record = bool(on)
        self._zero_rows(self._pi.shape[0])

    # the columns of the last pair results (diagnostics and tests)
    def _rows(self) -> np.ndarray:
        if not self._record:
            raise RuntimeError("per-pair results are recorded only with "
                               "Simulation.record_pair_forces = True")
        return self._pout

    @property
    def _pf(self) -> np.ndarray:
        """Force on i per pair, N (P, 3)."""
        return self._rows()[:, 0:3]

    @property
    def _pc(self) -> np.ndarray:
        """n × F_t per pair, N (P, 3): the tangential torque on i is R_i n × F_t."""
        return self._rows()[:, 3:6]

    @property
    def _pa(self) -> np.ndarray:
        """Type-A rolling magnitude μ_r F_crit per pair, N (P,)."""
        return self._rows()[:, 6]

    @property
    def _pm(self) -> np.ndarray:
        """Rolling torque on i per pair, N·m (P, 3); zeros when the rolling model has none."""
        if self._rolling_torque:
            return self._rows()[:, 7:10]
        return np.zeros((self._rows().shape[0], 3))

    @property
    def time(self) -> float:
        """Simulated time, s (steps × dt)."""
        return self.step_count * self.dt

    @property
    def n_particles(self) -> int:
        """Number of particles still in the domain."""
        return int(self._active.sum())

    def _original(self, arr: np.ndarray) -> np.ndarray:
        """``arr`` (internal order) in the original particle order (a new array), without
        the free room kept for insertions."""
        out = np.empty_like(arr)
        out[self._ids] = arr
        return out[: self._n_ids]

    @property
    def n_ids(self) -> int:
        """Number of particles ever in the run (given at the start plus inserted)."""
        return self._n_ids

    @property
    def active(self) -> np.ndarray:
        """(N,) bool: which of the particles (ids 0 … N-1, in the order given and inserted)
        are still in the domain."""
        return self._original(self._active)

    @property
    def positions(self) -> np.ndarray:
        """Positions (n_particles, 3) of the particles still in the domain, original order, m."""
        return self._original(self._x)[self.active]

    @property
    def velocities(self) -> np.ndarray:
        """Velocities (n_particles, 3), m/s."""
        return self._original(self._v)[self.active]

    @property
    def angular_velocities(self) -> np.ndarray:
        """Angular velocities (n_particles, 3), rad/s."""
        return self._original(self._w)[self.active]

    @property
    def radii(self) -> np.ndarray:
        """Radii (n_particles,), m."""
        return self._original(self._radius)[self.active]

    @property
    def n_pairs(self) -> int:
        """Number of candidate particle pairs in the neighbour list."""
        return len(self._pi)

    @property
    def n_asleep(self) -> int:
        """Number of spheres asleep now (:mod:`demcal.dem.sleep`)."""
        return int(np.count_nonzero(self._asleep[self._active]))

    @property
    def asleep(self) -> np.ndarray:
        """(n_particles,) bool: which of the particles still in the domain are asleep."""
        return self._original(self._asleep).astype(bool)[self.active]

    def sleep_summary(self) -> dict:
        """What sleeping did so far: the rule (None when off), the particle-steps of active
        spheres and the fraction of them spent asleep (not integrated), the spheres put to
        sleep and woken (counts, summed over the run)."""
        c = self.sleep_counts
        total = c["particle_steps"]
        return {
            "sleep": None if self.sleep is None else asdict(self.sleep),
            "particle_steps": total,
            "asleep_particle_steps": c["asleep_particle_steps"],
            "particle_steps_saved_fraction": (c["asleep_particle_steps"] / total
                                              if total else 0.0),
            "fell_asleep": c["fell_asleep"],
            "woke": c["woke"],
        }

    def kinetic_energy(self, z_min: float | None = None) -> float:
        """Translational + rotational kinetic energy of the active particles, J; with
        ``z_min`` (m) of those whose centre lies at or above z = ``z_min`` only."""
        a = self._active
        if z_min is not None:
            a = a & (self._x[:, 2] >= z_min)
        return float(0.5 * np.sum(self._mass[a] * np.sum(self._v[a] ** 2, axis=1))
                     + 0.5 * np.sum(self._inertia[a] * np.sum(self._w[a] ** 2, axis=1)))

    def _frame(self):
        x = self._original(self._x)
        v = self._original(self._v)
        w = self._original(self._w)
        gone = ~self.active
        x[gone] = np.nan
        v[gone] = np.nan
        w[gone] = np.nan
        return x, v, w
