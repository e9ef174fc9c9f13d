"""The rotating drum's DEM part: fill, spin up, and film the measuring window.

One job: from a :class:`~demcal.config.drum.DrumConfig` to the frames of the window (the
view along the axis, :func:`demcal.aor.drum_render.render_drum_view`) and the spheres at
the end (:class:`DrumOutcome`). The drum is a steel cylinder (axis along +y, from y = 0 to
y = depth, centre line x = z = 0) closed by two steel discs; all three are kinematic walls
(:class:`~demcal.dem.walls.MovingWall`) turning with one :class:`~demcal.dem.motion.Spin`
at ω = −Ω ŷ from t = 0, so that seen by the camera (looking along +y: x right, z up) the
drum turns anticlockwise, its bottom moving right at Ω R, and the free surface rises to
the right (a positive angle in :func:`demcal.aor.drum_measure.measure_drum`).

The spheres start on a jittered simple-cubic lattice filling the lowest sites of the drum
and collapse into a bed during the spin-up (no factory: the drum is closed). One engine
run throughout, so every contact keeps its spring history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from demcal.config.drum import DrumConfig
from demcal.errors import InputError
from demcal.scenes.instrument.engine import build_engine, time_step
from demcal.scenes.instrument.settle import RunLoop, RunOutcome
from demcal.scenes.packing import truncated_normal_radii

#: Nearest-neighbour distance of the start lattice, in largest diameters (a gap, so that
#: no two spheres touch at the start).
LATTICE_GAP = 1.04
#: Jitter of the start sites, in nearest-neighbour distances (breaks the lattice's symmetry).
LATTICE_JITTER = 0.01


def drum_axis_point(cfg: DrumConfig) -> np.ndarray:
    """The drum's centre (m): on its axis, half-way between the end walls."""
    return np.array([0.0, cfg.drum.depth / 2, 0.0])


def build_walls(cfg: DrumConfig, omega: float | None = None):
    """``(tube, end_0, end_1)``: the drum's bore and its two end discs, each a
    :class:`~demcal.dem.walls.MovingWall` spinning at ``-omega ŷ`` (rad/s; default the
    config's speed) about the axis x = z = 0."""
    from demcal.dem.motion import Spin
    from demcal.dem.walls import CylinderWall, DiscWall, MovingWall

    d, steel = cfg.drum, cfg.steel.name
    w = d.omega if omega is None else float(omega)
    R, L = d.diameter / 2, d.depth

    def spin():
        return Spin((0.0, -w, 0.0), (0.0, 0.0, 0.0), start_time=0.0)

    tube = MovingWall(CylinderWall(center=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0), radius=R,
                                   length=L, material=steel), spin())
    ends = [MovingWall(DiscWall(center=(0.0, y, 0.0), normal=(0.0, 1.0, 0.0), radius=R,
                                material=steel), spin()) for y in (0.0, L)]
    return tube, *ends


def lattice_fill(radii: np.ndarray, drum_radius: float, depth: float,
                 rng: np.random.Generator, *, gap: float = LATTICE_GAP,
                 jitter: float = LATTICE_JITTER) -> np.ndarray:
    """Start centres (m) of ``radii``: the lowest sites of a close-packed lattice (FCC as
    hexagonal layers in the drum's cross-section, stacked ABC along the axis: layer
    spacing s √(2/3)) of nearest-neighbour distance s = ``gap`` × the largest diameter,
    the sites keeping a sphere clear of the bore and the end walls, each jittered by up to
    ``jitter`` × s (seeded), in random order. Too few sites is an
    :class:`InputError`."""
    rmax = float(np.max(radii))
    s = gap * 2 * rmax
    jitter = jitter * s
    clear = 1.001 * rmax + jitter
    dy = s * math.sqrt(2.0 / 3.0)
    ys = np.arange(clear, depth - clear + 1e-12, dy)
    if ys.size == 0:
        ys = np.array([depth / 2])
    ys = ys + 0.5 * (depth - ys[-1] - ys[0])     # the layers centred between the end walls
    span = drum_radius - clear
    dz = s * math.sqrt(3.0) / 2
    m = int(math.ceil(span / s)) + 2
    i, k = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    layers = []
    for n_layer, y in enumerate(ys):
        shift = n_layer % 3                      # A, B, C: each layer shifted by a third
        x = (i + 0.5 * (k % 2) + shift / 2.0) * s
        z = (k + shift / 3.0) * dz
        layers.append(np.column_stack([x.ravel(), np.full(x.size, y), z.ravel()]))
    sites = np.vstack(layers)
    sites = sites[np.hypot(sites[:, 0], sites[:, 2]) <= span]
    if sites.shape[0] < radii.size:
        raise InputError(f"{radii.size} spheres do not fit on the drum's start lattice "
                         f"({sites.shape[0]} sites, spaced by the largest sphere): use fewer, a larger "
                         "drum, or a smaller particles.radius_sd or truncation_sd")
    key = sites[:, 2] + 1e-6 * s * rng.random(sites.shape[0])   # lowest first, ties random
    chosen = sites[np.argsort(key)[: radii.size]]
    chosen = chosen[rng.permutation(radii.size)]
    return chosen + rng.uniform(-jitter, jitter, chosen.shape)


def domain_box(cfg: DrumConfig):
    """The box outside which spheres are removed: 5 mm round the drum."""
    R, L, m = cfg.drum.diameter / 2, cfg.drum.depth, 0.005
    return (-R - m, -m, -R - m), (R + m, L + m, R + m)


@dataclass(kw_only=True)
class DrumOutcome(RunOutcome):
    """What the DEM part of a drum run produced (before measuring)."""

    frames: list                      # rendered views of the window (float32 in [0, 1])
    frame_times_s: list               # s
    circle: object                    # the drum's circle in the views (DrumCircle, px)
    px_per_m: float
    velocity: np.ndarray              # (M, 3) at the end, m/s
    angular_velocity: np.ndarray      # (M, 3) at the end, rad/s
    omega: float                      # the drum's angular speed, rad/s
    window_start_s: float
    bed_rotation: list = field(default_factory=list)  # (t, Ω_bed / Ω) at each frame


def bed_rotation_ratio(x: np.ndarray, v: np.ndarray, centre: np.ndarray, omega: float) -> float:
    """The bed's angular speed about the axis over the drum's, Ω_bed/Ω: the least-squares
    rate of the spheres' velocities about the axis, Ω_bed = Σ (r × v)·(−ŷ) / Σ r_⊥²,
    with r the centre's offset from the axis in the (x, z) plane (a rigid bed turning with
    the drum gives 1)."""
    rx, rz = x[:, 0] - centre[0], x[:, 2] - centre[2]
    # (r × v)·ŷ = rz vx − rx vz; the drum turns about −ŷ
    lz = -(rz * v[:, 0] - rx * v[:, 2])
    den = float(np.sum(rx ** 2 + rz ** 2))
    return float(np.sum(lz) / den / omega) if den > 0 and omega != 0 else math.nan


def simulate_drum(cfg: DrumConfig, out_dir=None, progress: bool = False) -> DrumOutcome:
    """Run the drum of ``cfg``: spin from t = 0, render a frame every ``run.frame_interval``
    over the window ``[spin_up_time, spin_up_time + window_time]``. Trajectory frames go
    to ``out_dir`` every ``run.output_every`` when both are given."""
    from demcal.aor.drum_render import render_drum_view

    p, rc, d = cfg.particles, cfg.run, cfg.drum
    rng = np.random.default_rng(p.seed)
    n = cfg.n_spheres
    radii = truncated_normal_radii(n, p.radius_mean, p.radius_sd, p.truncation_sd, rng)
    dt = time_step(cfg, radii)
    R = d.diameter / 2
    start = lattice_fill(radii, R, d.depth, rng, gap=LATTICE_GAP, jitter=LATTICE_JITTER)
    walls = build_walls(cfg)
    sim, warn = build_engine(cfg, start, radii, list(walls), dt=dt, domain=domain_box(cfg),
                             max_impact_speed=math.sqrt(2 * 9.81 * d.diameter) + d.omega * R)
    steps_of = lambda t: max(1, int(round(t / dt)))  # noqa: E731
    w0 = steps_of(rc.spin_up_time)
    end = int(math.ceil(rc.t_end / dt - 1e-9))      # RunLoop's last step
    n_frames = int(math.floor(rc.window_time / rc.frame_interval + 1e-9)) + 1
    # frame k at spin-up + k·interval (rounded to a step; the last one no later than the end)
    frame_steps = [min(w0 + int(round(k * rc.frame_interval / dt)), end) for k in range(n_frames)]
    centre = drum_axis_point(cfg)
    k_px = d.view_px_per_mm * 1e3
    frames, times, rot, circle = [], [], [], None

    with RunLoop(sim, cfg, dt, n_all=n, gid=np.arange(n), radii=radii, out_dir=out_dir,
                 progress=progress, title="drum") as loop:
        loop.phase = "spin-up"
        fi = 0
        while loop.running and fi < len(frame_steps):
            step = loop.advance(frame_steps[fi])
            if step >= frame_steps[fi]:
                loop.phase = "window"
                x = sim.positions
                img, circle = render_drum_view(x, sim.radii, centre, R, axis=(0.0, 1.0, 0.0),
                                               px_per_m=k_px)
                frames.append(img)
                times.append(float(sim.time))
                rot.append((float(sim.time),
                            bed_rotation_ratio(x, sim.velocities, centre, d.omega)))
                fi += 1
        loop.last_frame()
    if sim.n_removed:
        warn.append(f"{sim.n_removed} spheres left the drum (through a wall: the time step "
                    "or the speed is too high)")
    return DrumOutcome(position=sim.positions, radius=sim.radii, n_particles=n, n_inserted=n,
                   n_removed=sim.n_removed, steps=sim.step_count, dt=dt,
                   simulated_time_s=sim.time, stopped_because="t_end", settled_since=None,
                   engine_wall_time_s=loop.engine_wall, particle_steps=int(loop.particle_steps),
                   kinetic_energy_history=[], warnings=warn,
                   engine_profile_s=dict(sim.timings), sleep=sim.sleep_summary(),
                   frames=frames, frame_times_s=times,
                   circle=circle, px_per_m=k_px, velocity=sim.velocities,
                   angular_velocity=sim.angular_velocities, omega=d.omega,
                   window_start_s=w0 * dt, bed_rotation=rot)
