"""The DEM simulation: state arrays, the run loop, outputs, checkpoints and the blow-up guard.

A :class:`Simulation` is built from plain Python objects (materials, interaction pairs, a
:class:`ParticleSet`, walls); :mod:`demcal.config.scene` builds one from a scene file.
State lives in flat arrays indexed by particle id (stable over the run: a particle that
leaves the domain box is marked inactive, not moved). One step is

1. :func:`~demcal.dem.integrate.drift` — half kick and drift, plus the run's watch values;
2. a neighbour rebuild when a particle has moved more than half the skin (or one left);
3. :func:`~demcal.dem.forces.pair_forces` — every candidate pair once;
4. :func:`~demcal.dem.forces.gather` — per-particle sums, walls, gravity, second half kick.

All kernels are deterministic (no atomics, fixed summation order), so a run restarted from
a checkpoint continues bit for bit as the uninterrupted run.
"""

from __future__ import annotations

import contextlib
import math
import time as _time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numba
import numpy as np

from demcal.dem import io as dem_io
from demcal.dem import slots
from demcal.dem.forces import (
    ACC_COLUMNS, PAIR_COLUMNS, PAIR_COLUMNS_TORQUE, PAIR_CONSTANTS, WALL_CONSTANTS,
)
from demcal.dem.integrate import drift
from demcal.dem.materials import (
    InteractionPair, Material, effective_radius, effective_shear_modulus,
    effective_youngs_modulus,
)
from demcal.dem.neighbors import build_pairs, build_wall_pairs, grid_for
from demcal.dem.pair_blocks import COLOURS, SPILL_FRACTION, plan_blocks
from demcal.dem.placement import OVERLAP_TOLERANCE, placement_problems
from demcal.dem.walls import WallArrays, pack_walls
from demcal.errors import InputError, SimulationError

__all__ = ["ParticleSet", "RunResult", "Simulation"]

CHECKPOINT_VERSION = 2
#: Growth factor of the state arrays when :meth:`Simulation.insert` needs room.
GROWTH = 1.5
#: With cell ordering, the particles are re-sorted at every SORT_EVERY-th neighbour rebuild.
SORT_EVERY = 20
#: Per-particle state arrays (permuted together when the particles are re-sorted).
_PARTICLE_ARRAYS = ("_x", "_v", "_w", "_acc", "_alpha", "_radius", "_mass", "_inertia",
                    "_mat", "_fixed", "_active", "_ids")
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


class Simulation:
    """A DEM run of spheres and static walls with EDEM's Hertz-Mindlin + JKR contact model.

    Parameters
    ----------
    materials : sequence of Material
        All materials of particles and walls.
    interactions : sequence of InteractionPair
        One per pair of materials that can touch (particle–particle, particle–wall).
    particles : ParticleSet
    walls : sequence of walls from :mod:`demcal.dem.walls`
    dt : float, optional
        Time step, s; must not exceed the Rayleigh step of the smallest particle.
    dt_rayleigh_fraction : float
        Used when ``dt`` is None: dt = fraction × Rayleigh step (default 0.1).
    gravity : (3,) m/s²
    rolling_model : "A" or "C", optional
        EDEM's standard rolling friction (type A, the default) or the EPSD model (type C);
        the rolling slot of ``contact``.
    contact : ContactModel or str, optional
        The sub-model of each slot (:class:`demcal.dem.slots.ContactModel`) or a preset
        name (``"edem"``, the default, or ``"lammps_jkr"``).
    registry : Registry, optional
        The sub-models to choose from (default: :data:`demcal.dem.submodels.registry.REGISTRY`;
        another registry's kernels are compiled for it at first use).
    domain_min, domain_max : (3,) m, optional
        Particles leaving this box are removed (and counted).
    skin : float, optional
        Neighbour-list skin, m (default a quarter of the smallest radius).
    rolling_damping : float
        Viscous damping ratio η_r of the type-C model (Ai et al. 2011), default 0.3.
    max_impact_speed : float, optional
        Largest expected impact speed for the contact-time check (default: the largest
        initial speed plus the free-fall speed over the particles' height span).
    speed_limit : float, optional
        A particle faster than this (m/s) stops the run (default: half the smallest radius
        per step, beyond which contacts cannot be resolved).
    cell_order : bool, optional
        Keep the state arrays sorted by neighbour cell (re-sorted every
        ``SORT_EVERY`` rebuilds) for memory locality; about 2× faster force loops on a
        large packing given in random order. Default: on from 4000 particles (also when
        insertions bring the run there). Public
        arrays and outputs are always in the original particle order.
    overlap_tolerance : float
        Largest initial overlap accepted, as a fraction of the smaller radius (sphere–sphere)
        or of the radius (sphere–wall); default 0.05. A particle outside the domain box or
        behind a plane wall is an error too (:mod:`demcal.dem.placement`); ``math.inf``
        switches off all but the domain check.

    Spheres can be added during a run with :meth:`insert`; they get the ids that follow.
    """

    def __init__(self, materials: Sequence[Material], interactions: Sequence[InteractionPair],
                 particles: ParticleSet, walls: Sequence = (), *,
                 dt: float | None = None, dt_rayleigh_fraction: float = 0.1,
                 gravity=(0.0, 0.0, -9.81), rolling_model: str | None = None,
                 domain_min=None, domain_max=None, skin: float | None = None,
                 rolling_damping: float = 0.3, max_impact_speed: float | None = None,
                 speed_limit: float | None = None, cell_order: bool | None = None,
                 contact: "slots.ContactModel | str | None" = None,
                 registry: "slots.Registry | None" = None,
                 overlap_tolerance: float = OVERLAP_TOLERANCE):
        self.materials = list(materials)
        self.interactions = list(interactions)
        names = [m.name for m in self.materials]
        if not self.materials:
            raise InputError("no materials given")
        for m in self.materials:
            if not isinstance(m, Material):
                raise InputError(f"material is not a Material: {m!r}")
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise InputError(f"material {dup!r} defined twice")
        self._mat_index = {n: k for k, n in enumerate(names)}
        if rolling_model is not None and rolling_model not in ("A", "C"):
            raise InputError(f"rolling_model must be 'A' or 'C', got {rolling_model!r}")
        self._set_contact(contact, rolling_model, registry)
        if not (math.isfinite(rolling_damping) and rolling_damping >= 0):
            raise InputError(f"rolling_damping must be >= 0, got {rolling_damping}")
        self.rolling_damping = float(rolling_damping)
        g = np.array(gravity, dtype=np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise InputError(f"gravity must be three finite numbers, got {gravity!r}")
        self.gravity = g

        # particles
        pos = np.array(particles.position, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise InputError(f"particles: position must have shape (N, 3), got {pos.shape}")
        n = pos.shape[0]
        if n == 0:
            raise InputError("particles: none given")
        if not np.all(np.isfinite(pos)):
            raise InputError("particles: position has non-finite values")
        rad = np.array(particles.radius, dtype=np.float64).reshape(-1)
        if rad.shape == (1,) and n != 1:
            rad = np.full(n, rad[0])
        if rad.shape != (n,):
            raise InputError(f"particles: radius must have {n} values, got {rad.shape[0]}")
        if not np.all(np.isfinite(rad) & (rad > 0)):
            raise InputError(f"particles: radius must be positive, got {rad[~(rad > 0)][0]}")
        if isinstance(particles.material, str):
            pmat_names = [particles.material] * n
        else:
            pmat_names = list(particles.material)
            if len(pmat_names) != n:
                raise InputError(f"particles: material must be one name or {n} names")
        for nm in set(pmat_names):
            if nm not in self._mat_index:
                raise InputError(f"particles: unknown material {nm!r}")
        mat = np.array([self._mat_index[nm] for nm in pmat_names], dtype=np.int64)
        fixed = (np.zeros(n, bool) if particles.fixed is None
                 else np.array(particles.fixed, dtype=bool).reshape(-1))
        if fixed.shape != (n,):
            raise InputError(f"particles: fixed must have {n} values")
        vel = _vec_array(particles.velocity, n, "velocity")
        omg = _vec_array(particles.angular_velocity, n, "angular_velocity")
        vel[fixed] = 0.0
        omg[fixed] = 0.0

        # walls
        self._walls = list(walls)
        wa = pack_walls(self._walls, self._mat_index)

        # interaction table; every pair that can touch must be given
        table = self._build_table()
        pmats = sorted(set(mat.tolist()))
        wmats = sorted(set(wa.material.tolist()))
        for a_i, a in enumerate(pmats):
            for b in pmats[a_i:] + wmats:
                if table[a, b, slots.C_DEFINED] == 0.0:
                    raise InputError(
                        f"missing interaction pair [{names[a]!r}, {names[b]!r}]")

        # time step
        t_r = min(self.materials[m].rayleigh_time_step(float(rad[mat == m].min()))
                  for m in pmats)
        self.rayleigh_time_step = t_r
        if dt is None:
            if not (0.0 < dt_rayleigh_fraction <= 1.0):
                raise InputError(
                    f"dt_rayleigh_fraction must lie in (0, 1], got {dt_rayleigh_fraction}")
            dt = dt_rayleigh_fraction * t_r
        else:
            dt = float(dt)
            if not (math.isfinite(dt) and dt > 0):
                raise InputError(f"dt must be positive, got {dt}")
            if dt > t_r:
                raise InputError(
                    f"time step dt = {dt:.3g} s is above the Rayleigh time step {t_r:.3g} s "
                    f"of the smallest particle; use dt <= {0.2 * t_r:.3g} s")
        domain_lo = (np.full(3, -np.inf) if domain_min is None
                     else np.array(domain_min, dtype=np.float64).reshape(3))
        domain_hi = (np.full(3, np.inf) if domain_max is None
                     else np.array(domain_max, dtype=np.float64).reshape(3))
        if np.any(domain_lo >= domain_hi):
            raise InputError("domain_min must be below domain_max on every axis")
        if not overlap_tolerance >= 0:        # inf switches the start check off
            raise InputError(f"overlap_tolerance must be >= 0, got {overlap_tolerance}")
        self.overlap_tolerance = float(overlap_tolerance)
        bad = placement_problems(pos, rad, np.arange(n), wa, domain_lo, domain_hi,
                                 tolerance=self.overlap_tolerance)
        if bad:
            more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
            raise InputError(f"{next(iter(bad.values()))}{more}")
        r_min = float(rad.min())
        if skin is None:
            skin = 0.25 * r_min
        if not (math.isfinite(skin) and skin > 0):
            raise InputError(f"skin must be positive, got {skin}")

        rho = np.array([m.density for m in self.materials])[mat]
        mass = 4.0 / 3.0 * math.pi * rad**3 * rho
        state = {
            "x": pos, "v": vel, "w": omg, "radius": rad, "mass": mass,
            "inertia": 0.4 * mass * rad**2, "mat": mat, "fixed": fixed,
            "active": np.ones(n, bool),
        }
        state["ids"] = np.arange(n, dtype=np.int64)
        self._cell_order_auto = cell_order is None    # re-decided as insertions add particles
        if cell_order is None:
            cell_order = n >= PARALLEL_MIN_PARTICLES
        self._init_common(state, table, wa, dt=dt, skin=float(skin), domain_lo=domain_lo,
                          domain_hi=domain_hi, speed_limit=speed_limit,
                          cell_order=bool(cell_order))
        self._check_contact_time(max_impact_speed)
        with self._threads(None):
            self._rebuild()
            self._check_fixed_overlaps()
            # first force evaluation (no kick, no history increment)
            self._forces(first=True)

    # ------------------------------------------------------------------ construction
    def _set_contact(self, contact, rolling_model, registry) -> None:
        """Choose the sub-models; ``rolling_model`` is the older spelling of the rolling slot."""
        if registry is None:
            from demcal.dem.submodels.registry import REGISTRY as registry
        self.registry = registry
        if isinstance(contact, slots.ContactModel):
            if rolling_model is not None and rolling_model != contact.rolling:
                raise InputError(f"rolling_model = {rolling_model!r} contradicts the contact "
                                 f"model's rolling = {contact.rolling!r}")
            chosen = contact
        else:
            chosen = slots.contact_model(contact, rolling_model=rolling_model)
        chosen.ids(registry)                 # unknown names are errors here
        self.contact = chosen
        self.rolling_model = chosen.rolling

    def _build_table(self) -> np.ndarray:
        seen: set[tuple[int, int]] = set()
        pairs = []
        for ip in self.interactions:
            if not isinstance(ip, InteractionPair):
                raise InputError(f"interaction is not an InteractionPair: {ip!r}")
            a_name, b_name = ip.materials
            for nm in (a_name, b_name):
                if nm not in self._mat_index:
                    raise InputError(f"interaction {a_name}-{b_name}: unknown material {nm!r}")
            a, b = self._mat_index[a_name], self._mat_index[b_name]
            if (a, b) in seen:
                raise InputError(f"interaction pair [{a_name!r}, {b_name!r}] given twice")
            seen |= {(a, b), (b, a)}
            ma, mb = self.materials[a], self.materials[b]
            values = {**asdict(ip), **dict(ip.extra), "rolling_damping": self.rolling_damping,
                      "_name": f"{a_name}-{b_name}"}
            pairs.append((a, b, effective_youngs_modulus(ma, mb), effective_shear_modulus(ma, mb),
                          values))
        return slots.fill_table(self.registry, self.contact, len(self.materials), pairs)

    def _init_common(self, state, table, wa: WallArrays, *, dt, skin, domain_lo, domain_hi,
                     speed_limit, cell_order):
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
        self._table = table
        self._wa = wa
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

    def _check_fixed_overlaps(self) -> None:
        """Two fixed particles that overlap can never separate: a scene error."""
        pi, pj = self._pi, self._pj
        both = self._fixed[pi] & self._fixed[pj]
        if not np.any(both):
            return
        pi, pj = pi[both], pj[both]
        d = np.linalg.norm(self._x[pj] - self._x[pi], axis=1)
        bad = np.flatnonzero(d < self._radius[pi] + self._radius[pj])
        if len(bad):
            i, j = sorted((int(self._ids[pi[bad[0]]]), int(self._ids[pj[bad[0]]])))
            raise InputError(f"fixed particles {i} and {j} overlap")

    def _check_contact_time(self, max_impact_speed) -> None:
        """Warn when dt gives fewer than 10 steps per Hertz contact at the largest speed."""
        x, v = self._x, self._v
        if max_impact_speed is None:
            height = float(np.ptp(x[:, 2])) if len(x) > 1 else 0.0
            max_impact_speed = float(np.sqrt((v**2).sum(axis=1)).max()) + math.sqrt(
                2.0 * float(np.linalg.norm(self.gravity)) * height)
        self.contact_time_note = None
        if max_impact_speed <= 0:
            return
        worst = math.inf
        # the normal sub-model's estimate (Hertz unless it declares its own)
        contact_time = slots.hertz_contact_time_of(self.registry.get("normal", self.contact.normal))
        for m in set(self._mat.tolist()):
            sel = self._mat == m
            r = float(self._radius[sel].min())
            mass = float(self._mass[sel][np.argmin(self._radius[sel])])
            for b in range(self._table.shape[0]):
                if not self._table[m, b, slots.C_DEFINED]:
                    continue
                e_eff = self._table[m, b, slots.C_E]
                # particle-particle (two of the smallest) and particle-wall
                worst = min(worst,
                            contact_time(mass / 2, effective_radius(r, r), e_eff,
                                         max_impact_speed),
                            contact_time(mass, r, e_eff, max_impact_speed))
        self.min_contact_time = worst
        if self.dt > worst / 10.0:
            self.contact_time_note = (
                f"time step {self.dt:.3g} s gives fewer than 10 steps per Hertz contact "
                f"({worst:.3g} s at {max_impact_speed:.3g} m/s)")
            warnings.warn(self.contact_time_note, stacklevel=3)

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

    def _forces(self, first: bool = False, drift_next: bool = False):
        dt_hist = 0.0 if first else self.dt
        kick = 0.0 if first else 0.5 * self.dt
        k = self._kernels
        t0 = _time.perf_counter()
        k.pair_forces(self._x, self._v, self._w, self._radius, self._mass, self._mat,
                      self._table, self._start, self._pi, self._pj, self._block, COLOURS,
                      self._spill, self._pre, self._hist, self._pacc, self._pout,
                      self._models, dt_hist)
        t1 = _time.perf_counter()
        wa = self._wa
        if len(self._wowner):
            k.wall_forces(self._x, self._v, self._w, self._radius, self._mass, self._inertia,
                          self._mat, self._active, self._table, self._pacc, self._wowner,
                          self._wstart, self._welem, self._whist, wa.kind, wa.params,
                          wa.material, wa.wall, self._wpre, self._models, dt_hist)
        stats = k.gather(
            self._x, self._v, self._w, self._acc, self._alpha, self._radius, self._mass,
            self._inertia, self._fixed, self._active, self.gravity, self._pacc, dt_hist, kick,
            drift_next, self._x_ref, self._domain_lo, self._domain_hi)
        t2 = _time.perf_counter()
        self.timings["pair_forces"] += t1 - t0
        self.timings["gather"] += t2 - t1
        return stats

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
        if n_bad:
            raise self._blowup(f"{n_bad} particle(s) with non-finite position or velocity")
        if v2 > self.speed_limit**2:
            raise self._blowup(
                f"a particle reached {math.sqrt(v2):.3g} m/s (limit {self.speed_limit:.3g} m/s)")
        rebuild = d2 > (0.5 * self.skin) ** 2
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

    # ------------------------------------------------------------------ public state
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

    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy of the active particles, J."""
        a = self._active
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

    # ------------------------------------------------------------------ running
    def run(self, t_end: float, *, output_every: float | None = None, out_dir=None,
            progress: bool = False, stop_when: Callable[["Simulation"], bool] | None = None,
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
                            or (stop_when is not None and k % check_steps == 0))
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

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path) -> None:
        """Write the complete state (incl. neighbour lists and contact history) to ``path``."""
        wa = self._wa
        arrays = {
            "x": self._x, "v": self._v, "w": self._w, "acc": self._acc, "alpha": self._alpha,
            "radius": self._radius, "mass": self._mass, "inertia": self._inertia,
            "mat": self._mat, "fixed": self._fixed, "active": self._active, "ids": self._ids,
            "x_ref": self._x_ref, "start": self._start, "pi": self._pi, "pj": self._pj,
            "hist": self._hist, "wstart": self._wstart, "welem": self._welem,
            "whist": self._whist, "table": self._table, "gravity": self.gravity,
            "domain_lo": self._domain_lo, "domain_hi": self._domain_hi,
            "wall_kind": wa.kind, "wall_params": wa.params, "wall_material": wa.material,
            "wall_wall": wa.wall, "wall_bounds": wa.bounds,
        }
        meta = {
            "version": CHECKPOINT_VERSION,
            "materials": [asdict(m) for m in self.materials],
            "interactions": [asdict(ip) for ip in self.interactions],
            "dt": self.dt, "skin": self.skin, "rolling_model": self.rolling_model,
            "contact": asdict(self.contact),
            "rolling_damping": self.rolling_damping, "speed_limit": self.speed_limit,
            "cell_order": self.cell_order, "cell_order_auto": self._cell_order_auto,
            "pending": None if self._pending is None else [float(self._pending[0]),
                                                           float(self._pending[1]),
                                                           int(self._pending[2]),
                                                           int(self._pending[3])],
            "step_count": self.step_count, "n_removed": self.n_removed, "n_ids": self._n_ids,
            "overlap_tolerance": (self.overlap_tolerance if math.isfinite(self.overlap_tolerance)
                                  else "inf"),
            "n_rebuilds": self.n_rebuilds, "rayleigh_time_step": self.rayleigh_time_step,
            "contact_time_note": self.contact_time_note,
        }
        dem_io.save_checkpoint(path, arrays, meta)
        self.last_checkpoint = Path(path)

    @classmethod
    def load_checkpoint(cls, path) -> "Simulation":
        """Rebuild a simulation from :meth:`save_checkpoint`; it continues identically."""
        arrays, meta = dem_io.load_checkpoint(path)
        if meta.get("version") != CHECKPOINT_VERSION:
            raise InputError(f"{path}: unsupported checkpoint version {meta.get('version')!r} "
                             f"(this demcal writes version {CHECKPOINT_VERSION}; rerun the run)")
        self = cls.__new__(cls)
        self.materials = [Material(**m) for m in meta["materials"]]
        self.interactions = [InteractionPair(**{**ip, "materials": tuple(ip["materials"])})
                             for ip in meta["interactions"]]
        self._mat_index = {m.name: k for k, m in enumerate(self.materials)}
        self.rolling_damping = float(meta["rolling_damping"])
        self._set_contact(slots.ContactModel(**meta["contact"]), None, None)
        self.gravity = arrays["gravity"]
        self._walls = []
        wa = WallArrays(kind=arrays["wall_kind"], params=arrays["wall_params"],
                        material=arrays["wall_material"], wall=arrays["wall_wall"],
                        bounds=arrays["wall_bounds"])
        state = {k: np.ascontiguousarray(arrays[k]) for k in
                 ("x", "v", "w", "acc", "alpha", "radius", "mass", "inertia", "mat",
                  "fixed", "active", "ids")}
        self.rayleigh_time_step = float(meta["rayleigh_time_step"])
        self.contact_time_note = meta.get("contact_time_note")
        self._init_common(state, arrays["table"], wa, dt=meta["dt"], skin=meta["skin"],
                          domain_lo=arrays["domain_lo"], domain_hi=arrays["domain_hi"],
                          speed_limit=meta["speed_limit"], cell_order=bool(meta["cell_order"]))
        pend = meta.get("pending")
        self._pending = None if pend is None else (pend[0], pend[1], int(pend[2]), int(pend[3]))
        self.step_count = int(meta["step_count"])
        self.n_removed = int(meta["n_removed"])
        self._n_ids = int(meta.get("n_ids", self._x.shape[0]))
        self._cell_order_auto = bool(meta.get("cell_order_auto", False))
        self.overlap_tolerance = float(meta.get("overlap_tolerance", OVERLAP_TOLERANCE))  # "inf" too
        self.n_rebuilds = int(meta["n_rebuilds"])
        self._x_ref = np.ascontiguousarray(arrays["x_ref"])
        self._start = arrays["start"]
        self._pi = arrays["pi"]
        self._pj = arrays["pj"]
        self._hist = np.ascontiguousarray(arrays["hist"])
        self._wstart = arrays["wstart"]
        self._welem = arrays["welem"]
        self._whist = np.ascontiguousarray(arrays["whist"])
        with self._threads(None):
            self._pre = self._kernels.pair_prepare(
                self._pi, self._pj, self._radius, self._mass, self._inertia, self._mat,
                self._table, self._models, np.full((len(self._pi), PAIR_CONSTANTS), np.nan))
            self._prepare_walls()
        self._new_pair_results(len(self._pi))
        self.last_checkpoint = Path(path)
        return self


class _Progress:
    """A rich progress bar: simulated time, particles, kinetic energy, ETA."""

    def __init__(self, sim: Simulation, n_start: int, n_end: int):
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
