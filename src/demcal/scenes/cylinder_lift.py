"""The lifting-cylinder test's DEM part: pour into the tube, settle, lift, slump, settle.

One job: from a :class:`~demcal.config.cylinder.CylinderConfig` to the spheres left at the
end and the bed measured before the lift (:class:`Lift`). A steel tube (open at both ends,
:class:`~demcal.dem.walls.CylinderWall`) stands on a steel plate (a disc, upper face at
z = 0); spheres are inserted at ``particles.feed_rate`` into the upper ``feed_zone`` of the
tube (the funnel test's factory: :func:`demcal.scenes.packing.pack_in_funnel` into a zone
and :meth:`Simulation.insert`), fall and fill it. Once the fill has settled
(:class:`~demcal.scenes.instrument.settle.SettledCriterion`) its bulk density is measured
(:func:`bed_height`), and the tube — a kinematic wall (:class:`~demcal.dem.walls.MovingWall`
with a :class:`~demcal.dem.motion.Translation`) — is lifted at ``cylinder.lift_speed`` by
``lift_height``; the bed slumps into a heap on the plate, which settles by the same rule or
stops at ``run.t_end``. One engine run throughout: every contact keeps its spring history.
Spheres that run off the plate leave the box ``DROP_OUT_DEPTH`` below it and are counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from demcal.config.cylinder import CylinderConfig
from demcal.scenes.instrument.engine import DROP_OUT_DEPTH, build_engine, time_step
from demcal.scenes.instrument.settle import Feeder, RunLoop, RunOutcome, SettledCriterion
from demcal.scenes.packing import Frustum, truncated_normal_radii


def tube_zone(cfg: CylinderConfig) -> Frustum:
    """Where the factory inserts: the upper ``particles.feed_zone`` of the tube (a frustum
    with equal radii, so the packing's clearance keeps spheres off the tube's wall)."""
    c = cfg.cylinder
    z0 = (1.0 - cfg.particles.feed_zone) * c.height
    return Frustum(z_bottom=z0, radius_bottom=c.diameter / 2, radius_top=c.diameter / 2,
                   height=c.height - z0)


def build_walls(cfg: CylinderConfig):
    """``(plate, tube, motion)``: the plate, the tube as a moving wall and its (not yet
    started) translation upwards at ``lift_speed``."""
    from demcal.dem.motion import Translation
    from demcal.dem.walls import CylinderWall, DiscWall, MovingWall

    steel = cfg.steel.name
    plate = DiscWall(center=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                     radius=cfg.plate.diameter / 2, material=steel)
    motion = Translation((0.0, 0.0, cfg.cylinder.lift_speed), start_time=math.inf)
    tube = MovingWall(CylinderWall(center=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0),
                                   radius=cfg.cylinder.diameter / 2, length=cfg.cylinder.height,
                                   material=steel), motion)
    return plate, tube, motion


def domain_box(cfg: CylinderConfig):
    """The box outside which spheres are removed: ``DROP_OUT_DEPTH`` under the plate, 10 mm
    around it, and above the lifted tube."""
    half = cfg.plate.diameter / 2 + 0.01
    top = 2.0 * cfg.cylinder.height + 0.05
    return (-half, -half, -DROP_OUT_DEPTH), (half, half, top)


def bed_height(centres: np.ndarray, radii: np.ndarray, tube_radius: float,
               column: float) -> float:
    """Mean height of the bed's top surface in the tube (m): the top of the highest sphere
    (z + r) over each square column of side ``column`` whose centre lies at least half a
    column inside the tube, averaged over those columns (an empty column counts 0). The bed
    volume is the cross-section times this height (the volume under its top surface)."""
    n = int(math.ceil(tube_radius / column))
    edges = (np.arange(-n, n) + 0.5) * column
    cx, cy = np.meshgrid(edges, edges, indexing="ij")
    inside = np.hypot(cx, cy) <= tube_radius - 0.5 * column
    top = np.zeros(cx.shape)
    ix = np.floor(centres[:, 0] / column).astype(int) + n
    iy = np.floor(centres[:, 1] / column).astype(int) + n
    ok = (ix >= 0) & (ix < 2 * n) & (iy >= 0) & (iy < 2 * n)
    np.maximum.at(top, (ix[ok], iy[ok]), centres[ok, 2] + radii[ok])
    return float(top[inside].mean()) if inside.any() else math.nan


@dataclass(kw_only=True)
class Lift(RunOutcome):
    """What the DEM part of a cylinder run produced (before measuring the heap)."""

    fill_mass_kg: float              # mass in the tube before the lift
    fill_height_m: float             # bed height before the lift (bed_height)
    bulk_density_kg_m3: float        # fill_mass / (π D²/4 · fill_height)
    fill_settled: bool               # the fill met the settled rule (else fill_time_max)
    lift_start_s: float
    lift_end_s: float
    lift_height_m: float
    tube_bottom_m: float             # height of the tube's lower edge at the end


def simulate_lift(cfg: CylinderConfig, out_dir=None, progress: bool = False) -> Lift:
    """Run the DEM part of the lifting-cylinder test (see the module docstring).

    Phases: ``fill`` (feeding and settling, at most ``run.fill_time_max``), ``lift`` (the
    tube rising by ``lift_height`` at ``lift_speed``), ``slump`` (until settled or
    ``run.t_end``). Frames of all spheres go to ``out_dir`` every ``run.output_every``.
    """
    p, rc, c = cfg.particles, cfg.run, cfg.cylinder
    rng = np.random.default_rng(p.seed)
    radii = truncated_normal_radii(p.count, p.radius_mean, p.radius_sd, p.truncation_sd, rng)
    n_all = radii.size
    dt = time_step(cfg, radii)
    steps_of = lambda t: max(1, int(round(t / dt)))  # noqa: E731
    fill_end = steps_of(rc.fill_time_max)
    feed_steps = steps_of(p.feed_interval)
    batch = max(1, int(round(p.feed_rate * feed_steps * dt)))

    feeder = Feeder(radii, tube_zone(cfg), rng, batch, cfg.material.name)
    first = feeder.first_batch()
    plate, tube, motion = build_walls(cfg)
    sim, warn = build_engine(cfg, first, radii[: len(first)], [plate, tube], dt=dt,
                             domain=domain_box(cfg),
                             max_impact_speed=math.sqrt(2 * 9.81 * c.height) + c.lift_speed)
    feeder.started(len(first))

    crit = SettledCriterion(rc.settled_kinetic_energy, rc.settled_hold_time)
    feeding = not feeder.done
    fill_settled = False
    fill = {}
    lift_end_step = None
    stopped = "t_end"
    quiet = False

    def start_lift():
        nonlocal lift_end_step
        x, r = sim.positions, sim.radii
        inside = (np.hypot(x[:, 0], x[:, 1]) < c.diameter / 2) & (x[:, 2] > -r)
        mass = float(np.sum(cfg.material.density * 4 / 3 * math.pi * r[inside] ** 3))
        h = bed_height(x[inside], r[inside], c.diameter / 2, 2 * p.radius_mean)
        lift_h = c.lift_height if c.lift_height is not None else h + 4 * p.radius_max
        fill.update(mass=mass, height=h, lift_height=lift_h,
                    density=mass / (math.pi * c.diameter ** 2 / 4 * h) if h > 0 else math.nan)
        duration = lift_h / c.lift_speed
        motion.start_at(sim.time, duration)
        lift_end_step = sim.step_count + int(math.ceil(duration / dt))
        fill["start"], fill["end"] = sim.time, sim.time + duration
        loop.phase = "lift"
        crit.settled_since = None

    with RunLoop(sim, cfg, dt, n_all=n_all, gid=feeder.gid, radii=radii, out_dir=out_dir,
                 progress=progress, title="cylinder") as loop:
        loop.phase = "fill"
        while loop.running:
            step = loop.sim.step_count
            step = loop.advance(loop.next_event(feed_steps if feeding else None),
                                fill_end if loop.phase == "fill" and step < fill_end else loop.end_step,
                                lift_end_step if loop.phase == "lift" else loop.end_step)
            if loop.phase == "fill":
                if feeding and step % feed_steps == 0:
                    feeder.feed(sim)
                    feeding = not feeder.done
                elif not feeding and loop.is_check(step) and crit(sim):
                    fill_settled = True
                    start_lift()
                    continue
                if step >= fill_end:
                    start_lift()
            elif loop.phase == "lift":
                if step >= lift_end_step:
                    loop.phase = "slump"
            elif loop.is_check(step):
                quiet = crit(sim)
                if quiet:
                    stopped = "settled"
                    loop.last_frame()
                    break
    if not fill:                       # t_end came before the lift (refused by the config)
        start_lift()
    if loop.phase != "slump":
        warn.append(f"run.t_end = {rc.t_end:g} s came before the lift ended "
                    f"({fill['end']:.3f} s): the heap is not complete")
    if not fill_settled:
        warn.append(f"the fill had not settled by run.fill_time_max = {rc.fill_time_max:g} s "
                    "(or spheres were still being fed): lifted anyway")
    return Lift(position=sim.positions, radius=sim.radii, n_particles=n_all,
                n_inserted=feeder.n_placed, n_removed=sim.n_removed,
                fill_mass_kg=fill["mass"], fill_height_m=fill["height"],
                bulk_density_kg_m3=fill["density"], fill_settled=fill_settled,
                lift_start_s=fill["start"], lift_end_s=fill["end"],
                lift_height_m=fill["lift_height"],
                tube_bottom_m=float(motion.displacement(sim.time)[2]), steps=sim.step_count,
                dt=dt, simulated_time_s=sim.time, stopped_because=stopped,
                settled_since=crit.settled_since if quiet else None,
                engine_wall_time_s=loop.engine_wall, particle_steps=int(loop.particle_steps),
                kinetic_energy_history=[list(h) for h in crit.history], warnings=warn,
                engine_profile_s=dict(sim.timings), sleep=sim.sleep_summary())
