"""The DEM simulation: building one from plain Python objects; its parts in their own files.

A :class:`Simulation` is built from plain Python objects (materials, interaction pairs, a
:class:`ParticleSet`, walls); :mod:`demcal.config.scene` builds one from a scene file.
This file's one job is the construction: checking the inputs, choosing the contact
sub-models, filling the per-pair table, the time step and its contact-time check. The
class is composed of one part per job:

- :mod:`demcal.dem.state` — the state arrays and the public views of them;
- :mod:`demcal.dem.stepping` — the velocity-Verlet step, neighbour rebuilds, the run loop
  and the blow-up guard;
- :mod:`demcal.dem.insertion` — insertion into a running simulation and removal of the
  particles that leave the domain box;
- :mod:`demcal.dem.checkpoint` — saving and loading the complete state.

All kernels are deterministic (no atomics, fixed summation order), so a run restarted from
a checkpoint continues bit for bit as the uninterrupted run.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import asdict

import numpy as np

from demcal.dem import slots
from demcal.dem.checkpoint import CHECKPOINT_VERSION, Checkpoints
from demcal.dem.insertion import GROWTH, Insertion
from demcal.dem.materials import (
    InteractionPair, Material, effective_radius, effective_shear_modulus,
    effective_youngs_modulus,
)
from demcal.dem.placement import OVERLAP_TOLERANCE, placement_problems
from demcal.dem.sleep import SleepRule
from demcal.dem.state import (
    PARALLEL_MIN_PARTICLES, PHASES, ParticleSet, SimulationState, _vec_array,
)
from demcal.dem.stepping import SORT_EVERY, RunResult, Stepping
from demcal.dem.motion import WallMotions
from demcal.dem.walls import MovingWall, pack_walls
from demcal.errors import InputError

__all__ = ["ParticleSet", "RunResult", "Simulation", "SleepRule"]
#: Re-exported from the parts (their names were this module's before the split).
_REEXPORTED = (CHECKPOINT_VERSION, GROWTH, SORT_EVERY, PARALLEL_MIN_PARTICLES, PHASES)


class Simulation(SimulationState, Stepping, Insertion, Checkpoints):
    """A DEM run of spheres and static walls with EDEM's Hertz-Mindlin + JKR contact model.

    Parameters
    ----------
    materials : sequence of Material
        All materials of particles and walls.
    interactions : sequence of InteractionPair
        One per pair of materials that can touch (particle–particle, particle–wall).
    particles : ParticleSet
    walls : sequence of walls from :mod:`demcal.dem.walls`
        Static, or on a prescribed path (:class:`~demcal.dem.walls.MovingWall` with a
        :mod:`demcal.dem.motion` motion: a translation, a tabulated path, a spin).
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
    sleep : SleepRule, optional
        Let spheres at rest sleep (not integrated, their contacts with other sleepers not
        computed) until something disturbs them (:mod:`demcal.dem.sleep`); default None:
        no sphere sleeps, and the run is bit for bit the run without the option.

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
                 overlap_tolerance: float = OVERLAP_TOLERANCE,
                 sleep: SleepRule | None = None):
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
        moving = [(k, w.motion) for k, w in enumerate(self._walls) if isinstance(w, MovingWall)]
        motions = WallMotions(wa, moving) if moving else None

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
        if motions is not None:
            motions.update(0.0, dt)          # the moving walls where they are at t = 0
        if not overlap_tolerance >= 0:        # inf switches the start check off
            raise InputError(f"overlap_tolerance must be >= 0, got {overlap_tolerance}")
        self.overlap_tolerance = float(overlap_tolerance)
        if sleep is not None and not isinstance(sleep, SleepRule):
            raise InputError(f"sleep must be a SleepRule or None, got {sleep!r}")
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
                          cell_order=bool(cell_order), motions=motions, sleep=sleep)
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
