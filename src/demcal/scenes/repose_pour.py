"""The AoR test's pour: the funnel and disc, the fill, the feed rule, the run to settling.

One job: the DEM part of the angle-of-repose test (DESIGN §4), from a
:class:`~demcal.config.repose.ReposeConfig` to the spheres left at the end
(:class:`Pour`). A steel cone-frustum funnel whose outlet is ``funnel.outlet_height`` above
the upper face of a steel disc (z = 0, centred on the funnel axis); spheres are fed into the
upper part of the funnel at a rate (a particle factory, default; the feed rule
``particles.stop_feed`` may stop it once the heap's foot reaches the rim,
:func:`rim_occupancy`) or start in a loose packing inside it (:mod:`demcal.scenes.packing`);
they pour out and pile on the disc. The simulation box ends ``DROP_OUT_DEPTH`` below the disc
and a little beyond the disc and funnel sideways, so spheres that fall off the disc leave the
run and are counted. The run stops at ``run.t_end`` or once the heap has settled
(:class:`SettledCriterion`), whichever is first. :func:`simulate_pour` is the entry point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from demcal.config.repose import ReposeConfig
from demcal.errors import InputError
from demcal.scenes.packing import Frustum, pack_in_funnel, radii_for_mass, truncated_normal_radii

# below the disc: spheres that fall past its rim leave the run this far down (m)
DROP_OUT_DEPTH = 0.02
#: a sphere slower than this (m/s) is at rest for the ``stop_feed = "rim"`` rule
REST_SPEED = 0.05


def particle_radii(cfg: ReposeConfig, rng: np.random.Generator) -> np.ndarray:
    """Radii of all the run's spheres, from ``cfg.particles`` (m)."""
    p = cfg.particles
    if p.count is not None:
        return truncated_normal_radii(p.count, p.radius_mean, p.radius_sd, p.truncation_sd, rng)
    return radii_for_mass(p.total_mass, cfg.material.density, p.radius_mean, p.radius_sd,
                          p.truncation_sd, rng)


def initial_particles(cfg: ReposeConfig) -> tuple[np.ndarray, np.ndarray]:
    """Radii (N,) and centres (N, 3) of a packed fill of the funnel, from the seed (m)."""
    rng = np.random.default_rng(cfg.particles.seed)
    radii = particle_radii(cfg, rng)
    centres = pack_in_funnel(radii, funnel_frustum(cfg), rng)
    return radii, centres


def feed_zone(cfg: ReposeConfig) -> Frustum:
    """Where the factory inserts: the upper ``particles.feed_zone`` part of the funnel."""
    f = funnel_frustum(cfg)
    z0 = f.z_bottom + (1.0 - cfg.particles.feed_zone) * f.height
    return Frustum(z_bottom=z0, radius_bottom=float(f.radius_at(z0)), radius_top=f.radius_top,
                   height=f.z_top - z0)


def funnel_frustum(cfg: ReposeConfig) -> Frustum:
    f = cfg.funnel
    return Frustum(z_bottom=f.outlet_height, radius_bottom=f.outlet_diameter / 2,
                   radius_top=f.top_diameter / 2, height=f.height)


def _mesh_wall(path: str, material: str, scale: float):
    from demcal.dem.walls import MeshWall

    if not Path(path).is_file():
        raise InputError(f"{path}: no such STL file")
    return MeshWall.from_stl(path, material, scale=scale)


def build_walls(cfg: ReposeConfig) -> list:
    """The funnel (cone frustum or STL) and the disc (or STL), both of ``cfg.steel``."""
    from demcal.dem.walls import ConeWall, DiscWall

    steel = cfg.steel.name
    f, d = cfg.funnel, cfg.disc
    if f.stl:
        funnel = _mesh_wall(f.stl, steel, f.stl_scale)
    else:
        funnel = ConeWall(center=(0.0, 0.0, f.outlet_height), axis=(0.0, 0.0, 1.0),
                          radius_bottom=f.outlet_diameter / 2, radius_top=f.top_diameter / 2,
                          height=f.height, material=steel)
    if d.stl:
        disc = _mesh_wall(d.stl, steel, d.stl_scale)
    else:
        disc = DiscWall(center=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), radius=d.diameter / 2,
                        material=steel)
    return [funnel, disc]


def domain_box(cfg: ReposeConfig, top_z: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The box outside which spheres are removed: 20 mm under the disc, a margin around it."""
    half = max(cfg.disc.diameter, cfg.funnel.top_diameter) / 2 + 0.01
    z_top = max(top_z, cfg.funnel.outlet_height + cfg.funnel.height) + 0.05
    return (-half, -half, -DROP_OUT_DEPTH), (half, half, z_top)


def time_step(cfg: ReposeConfig, radii: np.ndarray) -> float:
    """dt = ``run.dt_rayleigh_fraction`` × Rayleigh step of the smallest sphere (s)."""
    return cfg.run.dt_rayleigh_fraction * cfg.material.to_engine().rayleigh_time_step(
        float(np.min(radii)))


def make_simulation(cfg: ReposeConfig, position, radius, velocity=None, angular_velocity=None, *,
                    dt: float, top_z: float):
    """A :class:`demcal.dem.Simulation` of the instrument with these spheres (t = 0)."""
    import warnings

    from demcal.dem.simulation import ParticleSet, Simulation

    materials, interactions = cfg.engine_materials()
    particles = ParticleSet(position=position, radius=radius, material=cfg.material.name,
                            velocity=velocity, angular_velocity=angular_velocity)
    lo, hi = domain_box(cfg, top_z)
    # impact speed for the engine's contact-time check: free fall from the top of the box
    v_max = math.sqrt(2 * 9.81 * (hi[2] - lo[2]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = Simulation(materials, interactions, particles, build_walls(cfg), dt=dt,
                         contact=cfg.contact_model(), domain_min=lo, domain_max=hi,
                         max_impact_speed=v_max,
                         skin=cfg.run.skin_fraction * cfg.particles.radius_min)
    sim.repose_warnings = [str(w.message) for w in caught]
    return sim


def build_simulation(cfg: ReposeConfig):
    """The :class:`demcal.dem.Simulation` of the AoR test with the packed fill, at t = 0."""
    radii, centres = initial_particles(cfg)
    return make_simulation(cfg, centres, radii, dt=time_step(cfg, radii),
                           top_z=float(centres[:, 2].max() + radii.max()))


class SettledCriterion:
    """``stop_when`` for :meth:`Simulation.run`: true once the mean kinetic energy per
    particle has stayed below ``threshold`` (J) for ``hold_time`` (s).

    The clock of the quiet interval starts at the first check below the threshold and
    restarts whenever a check is above it; ``settled_since`` keeps its start.
    """

    def __init__(self, threshold: float, hold_time: float):
        self.threshold = threshold
        self.hold_time = hold_time
        self.settled_since: float | None = None
        self.history: list[tuple[float, float]] = []  # (t, mean kinetic energy per particle)

    def __call__(self, sim) -> bool:
        n = max(int(sim.n_particles), 1)
        ke = float(sim.kinetic_energy()) / n
        t = float(sim.time)
        self.history.append((t, ke))
        if ke >= self.threshold or not math.isfinite(ke):
            self.settled_since = None
            return False
        if self.settled_since is None:
            self.settled_since = t
        return t - self.settled_since >= self.hold_time - 1e-12


@dataclass
class Pour:
    """What the DEM part of an AoR run produced (before measuring)."""

    position: np.ndarray          # (M, 3) spheres left at the end, m
    radius: np.ndarray            # (M,)
    n_particles: int              # all spheres of the run (inserted or packed)
    n_inserted: int               # how many got into the funnel (factory: may stop short)
    n_removed: int                # left the box (fell off the disc)
    steps: int
    dt: float
    simulated_time_s: float
    stopped_because: str          # "settled" or "t_end"
    settled_since: float | None
    engine_wall_time_s: float
    particle_steps: int           # Σ over steps of the spheres in the run
    engine_runs: int              # Simulation objects the pour took (one)
    kinetic_energy_history: list
    warnings: list
    feed_stopped_s: float | None = None    # when the factory stopped feeding
    feed_stop_reason: str | None = None
    #: the engine's wall time by phase (Simulation.timings, insertion included), s
    engine_profile_s: dict = field(default_factory=dict)


class _PourProgress:
    """A rich bar over simulated time: particles, kinetic energy, ETA."""

    def __init__(self, t_end: float):
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.progress = Progress(
            TextColumn("[bold]repose"), BarColumn(), TextColumn("t = {task.fields[t]:.3f} s"),
            TextColumn("{task.fields[n]} particles"), TextColumn("KE {task.fields[ke]:.3g} J"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
        self.task = self.progress.add_task("pour", total=t_end, t=0.0, n=0, ke=0.0)
        self.progress.start()

    def update(self, t: float, n: int, ke: float) -> None:
        self.progress.update(self.task, completed=t, t=t, n=n, ke=ke)

    def close(self) -> None:
        self.progress.stop()


def rim_occupancy(cfg: ReposeConfig, centres: np.ndarray, radii: np.ndarray,
                  velocities: np.ndarray) -> float:
    """Fraction of the disc's rim held by spheres at rest on its outer ring.

    The outer ring is the band of one mean diameter inside the rim, on the disc (centre
    below two mean diameters); a sphere there counts when slower than ``REST_SPEED``.
    Returns Σ 2 r over those spheres divided by the rim's circumference π D: about 1 when
    the heap's foot lines the whole rim.
    """
    d_mean = 2.0 * cfg.particles.radius_mean
    rim = cfg.disc.diameter / 2
    rho = np.hypot(centres[:, 0], centres[:, 1])
    speed = np.linalg.norm(velocities, axis=1)
    ring = ((rho > rim - d_mean) & (rho < rim + radii) & (centres[:, 2] < 2 * d_mean)
            & (centres[:, 2] > -radii) & (speed < REST_SPEED))
    return float(2.0 * radii[ring].sum() / (math.pi * cfg.disc.diameter))


def simulate_pour(cfg: ReposeConfig, out_dir=None, progress: bool = False) -> Pour:
    """Run the DEM part of the AoR test: fill (factory or packed), pour, settle.

    One engine run: a single :class:`Simulation` from the first batch to the end. The
    factory inserts a batch every ``particles.feed_interval`` at free places of the feed
    zone (:meth:`Simulation.insert`, skipping a sphere that would overlap), so the
    contacts keep their spring histories throughout. Feeding stops when the set count is
    in, or with ``particles.stop_feed = "rim"`` once the heap's foot lines
    ``particles.rim_fraction`` of the disc's rim (:func:`rim_occupancy`). The settling
    check starts when feeding has stopped. Frames of all spheres (NaN before insertion
    and after removal) go to ``out_dir`` every ``run.output_every`` s.
    """
    from demcal.dem.io import TrajectoryWriter

    p, rc = cfg.particles, cfg.run
    rng = np.random.default_rng(p.seed)
    radii = particle_radii(cfg, rng)
    n_all = radii.size
    dt = time_step(cfg, radii)
    step_of = lambda t: max(1, int(round(t / dt)))  # noqa: E731
    end_step = int(math.ceil(rc.t_end / dt - 1e-9))
    out_steps = step_of(rc.output_every) if (rc.output_every is not None and out_dir is not None) else None
    check_steps = step_of(rc.check_every)
    bar_steps = step_of(0.01)  # the bar moves every 10 ms of simulated time
    top_z = cfg.funnel.outlet_height + cfg.funnel.height
    gid = np.full(n_all, -1, np.int64)         # engine id -> index into radii
    placed = np.zeros(n_all, bool)

    if p.fill == "packed":
        first = pack_in_funnel(radii, funnel_frustum(cfg), rng)
        got = np.arange(n_all)
        feed_steps = None
        top_z = max(top_z, float((first[:, 2] + radii).max()))
    else:
        feed_steps = step_of(p.feed_interval)
        batch = max(1, int(round(p.feed_rate * feed_steps * dt)))
        zone = feed_zone(cfg)
        first = pack_in_funnel(radii[:batch], zone, rng, z_max=zone.z_top, order="random")
        got = np.arange(len(first))
    sim = make_simulation(cfg, first, radii[got], dt=dt, top_z=top_z)
    gid[: len(got)] = got
    placed[got] = True
    warn = list(sim.repose_warnings)
    feeding = feed_steps is not None and not placed.all()
    feed_stop: tuple[float, str] | None = None

    crit = SettledCriterion(rc.settled_kinetic_energy, rc.settled_hold_time)
    writer = TrajectoryWriter(out_dir, radii) if out_steps else None
    bar = _PourProgress(rc.t_end) if progress else None
    particle_steps = 0
    engine_wall = 0.0
    stopped = "t_end"
    quiet = False        # the settling criterion held at the last check

    def frame():
        fx, fv, fw = (np.full((n_all, 3), np.nan) for _ in range(3))
        idx = gid[np.flatnonzero(sim.active)]
        fx[idx], fv[idx], fw[idx] = sim.positions, sim.velocities, sim.angular_velocities
        writer.append(sim.time, fx, fv, fw)

    def next_event(step: int, every: int | None) -> int:
        return (step // every + 1) * every if every else end_step

    try:
        if writer is not None:
            frame()
        while sim.step_count < end_step:
            step = sim.step_count
            nxt = min(end_step, next_event(step, out_steps), next_event(step, check_steps),
                      next_event(step, bar_steps if bar is not None else None),
                      next_event(step, feed_steps if feeding else None))
            n_before = sim.n_particles
            rr = sim.run(nxt * dt)
            engine_wall += rr.wall_time_s
            particle_steps += rr.steps * (n_before + sim.n_particles) // 2
            step = sim.step_count
            if writer is not None and (step % out_steps == 0 or step >= end_step):
                frame()
            if bar is not None:
                bar.update(sim.time, sim.n_particles, sim.kinetic_energy())
            if feeding and step % feed_steps == 0 and step < end_step:
                pending = np.flatnonzero(~placed)
                if p.stop_feed == "rim" and rim_occupancy(
                        cfg, sim.positions, sim.radii, sim.velocities) >= p.rim_fraction:
                    feed_stop = (sim.time, "the heap's foot reached the disc rim")
                else:
                    new = pending[:batch]
                    pos = pack_in_funnel(radii[new], zone, rng, z_max=zone.z_top,
                                         obstacles=(sim.positions, sim.radii), order="random")
                    if len(pos):
                        ids = sim.insert(pos, radii[new[: len(pos)]], cfg.material.name,
                                         on_overlap="skip")
                        ok = ids >= 0
                        gid[ids[ok]] = new[: len(pos)][ok]
                        placed[new[: len(pos)][ok]] = True
                    if placed.all():
                        feed_stop = (sim.time, "all particles fed")
                feeding = feed_stop is None
            elif not feeding and step % check_steps == 0:
                quiet = crit(sim)
                if quiet and rc.stop_when_settled:
                    stopped = "settled"
                    if writer is not None and step % out_steps != 0:
                        frame()
                    break
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
    return Pour(position=sim.positions, radius=sim.radii, n_particles=n_all,
                n_inserted=int(placed.sum()), n_removed=sim.n_removed, steps=sim.step_count, dt=dt,
                simulated_time_s=sim.time, stopped_because=stopped,
                settled_since=crit.settled_since if (stopped == "settled" or quiet) else None,
                engine_wall_time_s=engine_wall, particle_steps=int(particle_steps),
                engine_runs=1, kinetic_energy_history=[list(h) for h in crit.history],
                warnings=warn, feed_stopped_s=None if feed_stop is None else feed_stop[0],
                feed_stop_reason=None if feed_stop is None else feed_stop[1],
                engine_profile_s=dict(sim.timings))
