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
from demcal.scenes.instrument.engine import DROP_OUT_DEPTH, build_engine, time_step  # noqa: F401
from demcal.scenes.instrument.settle import (Feeder, RunLoop, RunOutcome,  # noqa: F401
                                            SettledCriterion, SettleProbes, SettleSnapshot)
from demcal.scenes.packing import Frustum, pack_in_funnel, radii_for_mass, truncated_normal_radii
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


def make_simulation(cfg: ReposeConfig, position, radius, velocity=None, angular_velocity=None, *,
                    dt: float, top_z: float):
    """A :class:`demcal.dem.Simulation` of the instrument with these spheres (t = 0)."""
    lo, hi = domain_box(cfg, top_z)
    # impact speed for the engine's contact-time check: free fall from the top of the box
    v_max = math.sqrt(2 * 9.81 * (hi[2] - lo[2]))
    sim, caught = build_engine(cfg, position, radius, build_walls(cfg), dt=dt, domain=(lo, hi),
                               max_impact_speed=v_max, velocity=velocity,
                               angular_velocity=angular_velocity)
    sim.repose_warnings = caught
    return sim


def build_simulation(cfg: ReposeConfig):
    """The :class:`demcal.dem.Simulation` of the AoR test with the packed fill, at t = 0."""
    radii, centres = initial_particles(cfg)
    return make_simulation(cfg, centres, radii, dt=time_step(cfg, radii),
                           top_z=float(centres[:, 2].max() + radii.max()))


@dataclass(kw_only=True)
class Pour(RunOutcome):
    """What the DEM part of an AoR run produced (before measuring)."""

    engine_runs: int = 1                   # Simulation objects the pour took (one)
    feed_stopped_s: float | None = None    # when the factory stopped feeding
    feed_stop_reason: str | None = None
    settle_probes: list[SettleSnapshot] = field(default_factory=list)  # run.settle_probes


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
    p, rc = cfg.particles, cfg.run
    rng = np.random.default_rng(p.seed)
    radii = particle_radii(cfg, rng)
    n_all = radii.size
    dt = time_step(cfg, radii)
    steps_of = lambda t: max(1, int(round(t / dt)))  # noqa: E731
    top_z = cfg.funnel.outlet_height + cfg.funnel.height

    if p.fill == "packed":
        feeder = Feeder(radii, funnel_frustum(cfg), rng, n_all, cfg.material.name)
        first = pack_in_funnel(radii, funnel_frustum(cfg), rng)
        feed_steps = None
        top_z = max(top_z, float((first[:, 2] + radii).max()))
    else:
        feed_steps = steps_of(p.feed_interval)
        batch = max(1, int(round(p.feed_rate * feed_steps * dt)))
        feeder = Feeder(radii, feed_zone(cfg), rng, batch, cfg.material.name)
        first = feeder.first_batch()
    sim = make_simulation(cfg, first, radii[: len(first)], dt=dt, top_z=top_z)
    feeder.started(len(first))
    warn = list(sim.repose_warnings)
    feeding = feed_steps is not None and not feeder.done
    feed_stop: tuple[float, str] | None = None

    floor = {"all": None, "base": 0.0}            # the disc's top face is z = 0
    crit = SettledCriterion(rc.settled_kinetic_energy, rc.settled_hold_time,
                            z_floor=floor[rc.settle_scope])
    probes = SettleProbes(rc.settle_probes)
    # with probes, the other scope's rule is watched too (it stops nothing)
    shadow = (SettledCriterion(rc.settled_kinetic_energy, rc.settled_hold_time,
                               z_floor=floor["base" if rc.settle_scope == "all" else "all"])
              if rc.settle_probes else None)
    stopped = "t_end"
    quiet = False        # the settling criterion held at the last check
    with RunLoop(sim, cfg, dt, n_all=n_all, gid=feeder.gid, radii=radii, out_dir=out_dir,
                 progress=progress, title="repose") as loop:
        while loop.running:
            step = loop.advance(loop.next_event(feed_steps if feeding else None))
            if feeding and step % feed_steps == 0 and step < loop.end_step:
                if p.stop_feed == "rim" and rim_occupancy(
                        cfg, sim.positions, sim.radii, sim.velocities) >= p.rim_fraction:
                    feed_stop = (sim.time, "the heap's foot reached the disc rim")
                else:
                    feeder.feed(sim)
                    if feeder.done:
                        feed_stop = (sim.time, "all particles fed")
                feeding = feed_stop is None
            elif not feeding and loop.is_check(step):
                quiet = crit(sim)
                probes(crit, sim, loop)
                if shadow is not None:
                    shadow(sim)
                    probes(shadow, sim, loop)
                if quiet and rc.stop_when_settled:
                    stopped = "settled"
                    loop.last_frame()
                    break
    return Pour(position=sim.positions, radius=sim.radii, n_particles=n_all,
                n_inserted=feeder.n_placed, n_removed=sim.n_removed, steps=sim.step_count, dt=dt,
                simulated_time_s=sim.time, stopped_because=stopped,
                settled_since=crit.settled_since if (stopped == "settled" or quiet) else None,
                engine_wall_time_s=loop.engine_wall, particle_steps=int(loop.particle_steps),
                engine_runs=1, kinetic_energy_history=[list(h) for h in crit.history],
                warnings=warn, feed_stopped_s=None if feed_stop is None else feed_stop[0],
                feed_stop_reason=None if feed_stop is None else feed_stop[1],
                engine_profile_s=dict(sim.timings), sleep=sim.sleep_summary(),
                settle_probes=probes.snapshots)
