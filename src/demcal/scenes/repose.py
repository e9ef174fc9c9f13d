"""The angle-of-repose test in DEM (DESIGN §4): funnel → heap on a disc → AoR.

The study's instrument, simplified as it did: a steel cone-frustum funnel whose outlet is
``funnel.outlet_height`` above the upper face of a steel disc (z = 0, centred on the funnel
axis). Spheres are fed into the upper part of the funnel at a rate (a particle factory,
default) or start in a loose packing inside it (:mod:`demcal.scenes.packing`); they
pour out and pile on the disc; the simulation box ends 20 mm below the disc and a little
beyond the disc and funnel sideways, so spheres that fall off the disc leave the run and are
counted. The run stops at ``run.t_end`` or once the heap has settled — the mean kinetic
energy per particle below ``run.settled_kinetic_energy`` for ``run.settled_hold_time`` —
whichever is first. The settled heap is measured like a photo: side-view silhouettes
(:func:`demcal.aor.heap_profile`), the Gaussian inflection method
(:func:`demcal.aor.gaussian_aor`) and height/diameter.

:func:`run_repose` is the library entry point (the CLI and the calibration campaign call
it); it writes ``result.json``, two PNGs and the trajectory (``trajectory.npz``, ``vtk/``).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from demcal.config.repose import ReposeConfig
from demcal.dem.io import write_result_json
from demcal.jsonio import to_jsonable
from demcal.errors import InputError
from demcal.scenes.packing import Frustum, pack_in_funnel, radii_for_mass, truncated_normal_radii

# below the disc: spheres that fall past its rim leave the run this far down (m)
DROP_OUT_DEPTH = 0.02
#: a sphere slower than this (m/s) is at rest for the ``stop_feed = "rim"`` rule
REST_SPEED = 0.05


@dataclass
class ReposeResult:
    """Outcome of one AoR run (angles in degrees, times in s, counts of spheres)."""

    angle_deg: float                 # Gaussian method, mean of the flanks
    left_deg: float
    right_deg: float
    r_squared: float
    height_diameter_deg: float       # arctan(2H/D)
    line_fit_deg: float              # straight lines on each flank, 20-80 % of the height
    heap_height_mm: float
    n_particles: int                 # spheres at the start
    n_heap: int                      # spheres on the disc at the end
    n_removed: int                   # fell off the disc (left the box)
    n_in_funnel: int                 # still above the outlet at the end
    stopped_because: str             # "settled" or "t_end"
    settled_time_s: float | None     # start of the final quiet interval, if settled
    simulated_time_s: float
    wall_time_s: float
    steps: int
    dt_s: float
    seed: int
    n_inserted: int = 0              # got into the funnel (factory; = n_particles normally)
    heap_shape: str = "heap"         # heap | truncated_above_inflection | tower | dome | flat | none
    engine_runs: int = 1
    bond_number: dict[str, float] = field(default_factory=dict)  # Bo of the mean sphere (pp, pw)
    notes: list[str] = field(default_factory=list)  # jams, failed fits, engine warnings
    out_dir: str | None = None
    files: dict[str, str] = field(default_factory=dict)

    def aor_dict(self) -> dict[str, float]:
        return {
            "angle_deg": self.angle_deg,
            "left_deg": self.left_deg,
            "right_deg": self.right_deg,
            "r_squared": self.r_squared,
        }


# ---------------------------------------------------------------------------- building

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


# ---------------------------------------------------------------------------- measuring

def heap_selection(cfg: ReposeConfig, centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks (the heap, still in the funnel) of the final spheres.

    The heap is what a photo of the disc shows: the largest cluster of touching spheres
    (:func:`demcal.aor.heap_particles`) among those below the outlet and not below the disc
    face by more than a diameter. It includes a cohesive heap's overhangs beyond the rim
    and spheres hanging on at the rim; it leaves out spheres falling past the rim, still
    in flight or lying apart.
    """
    from demcal.aor import heap_particles

    in_funnel = centres[:, 2] > cfg.funnel.outlet_height
    below = (~in_funnel) & (centres[:, 2] > -2 * radii)
    on_disc = np.zeros(len(radii), bool)
    idx = np.flatnonzero(below & (centres[:, 2] + radii > 0.0))
    if idx.size:
        on_disc[idx[heap_particles(centres[idx], radii[idx], base_z=0.0)]] = True
    return on_disc, in_funnel


#: heap_shape values of an AoR run (DESIGN §8 result.json).
HEAP_SHAPES = ("heap", "truncated_above_inflection", "tower", "dome", "flat", "none")
#: Above this height/diameter angle (deg) a heap is a tower, whatever the fit says.
TOWER_HD_DEG = 60.0
#: A heap the Gaussian refuses (the rim not cutting it) is a tower above this
#: height/diameter angle (deg), a low dome below it.
STEEP_HD_DEG = 45.0
#: A Gaussian heap standing on the disc has its inflection points at e^(-1/2) = 61 % of its
#: crest height. A fit that puts them below this fraction of the crest has its asymptote
#: y0 far below the disc (y0 < -0.69 H): it describes the cap of a taller Gaussian, a dome
#: convex down to its foot, and its "inflection" angle is an extrapolation, not the heap's.
DOME_INFLECTION_FRACTION = 1.0 / 3.0


@dataclass
class HeapMeasurement:
    """What the estimators make of a simulated heap's side view.

    ``heap_shape`` is "heap" (the Gaussian fit measures it), "truncated_above_inflection"
    (the disc rim cuts the flanks above the fit's inflection points: the Gaussian angle is
    undefined and ``fallback = "line_fit"`` gives the line fit instead), "tower"
    (height/diameter above ``TOWER_HD_DEG``, or the Gaussian refuses a heap that the rim
    does not cut and height/diameter is above ``STEEP_HD_DEG``), "dome" (the Gaussian
    refuses a heap the rim does not cut, height/diameter at most ``STEEP_HD_DEG``: no
    inflection point inside the profile, or the fit's inflection points below
    ``DOME_INFLECTION_FRACTION`` of the crest: the profile is convex down to its foot — a
    few layers left after most spheres ran off, or a dome with a steep edge at the rim),
    "flat" or "none" (nothing on the disc). ``edge_mm`` holds the heights
    where the profile ends, left and right (mm).
    """

    profile: object
    fit: object | None               # GaussianAoR
    height_diameter_deg: float
    error: str | None
    line_fit: object | None = None   # LineAoR: straight lines through 20-80 % of the height
    heap_shape: str = "heap"
    fallback: str | None = None
    edge_mm: tuple[float, float] = (math.nan, math.nan)
    note: str | None = None
    refused_fit: object | None = None  # the best Gaussian of a refused heap (for the figure)


def profile_edges(profile, diameter_mm: float) -> tuple[float, float]:
    """Heights (mm) of the profile's ends: the highest point within one sphere diameter of
    each end. A complete heap ends in its foot (about a sphere); one cut by the rim ends
    in a wall as high as the cut."""
    x, y = profile.x_mm, profile.y_mm
    return (float(y[x <= x[0] + diameter_mm].max()), float(y[x >= x[-1] - diameter_mm].max()))


def measure_heap(centres: np.ndarray, radii: np.ndarray, *, pixel_mm: float = 0.5,
                 azimuths_deg=(0.0, 45.0, 90.0, 135.0), per_flank: bool = False,
                 disc_diameter: float | None = None) -> HeapMeasurement:
    """AoR of a heap of spheres on the plane z = 0 (centres, radii in m), as a photo sees it.

    The side-view profile (:func:`demcal.aor.heap_profile`: the outer envelope of the
    spheres' silhouettes, averaged over ``azimuths_deg``) is measured by the Gaussian
    inflection method, height/diameter and the line fit, and the heap's shape is told
    (see :class:`HeapMeasurement`). The rim cuts the heap when both ends of the profile
    stand higher than two sphere diameters and a quarter of the crest height (a foot is
    lower) and, with ``disc_diameter`` (m) given, the profile spans the disc (to within
    two diameters); it cuts it *above* the inflection points
    when the fit refuses such a profile or puts its inflection height below an end:
    the flank under the inflection point is then missing and the Gaussian angle would be
    an extrapolation. The line fit on what is left of the flanks (from the cut up to 90 % of
    the height, the rim's wall one diameter trimmed off) is then the fallback. A heap the estimator cannot fit gives ``fit = None``
    and the reason in ``error``.
    """
    from demcal.aor import Profile, gaussian_aor, heap_profile, height_diameter_aor, line_fit_aor

    if len(radii) == 0:
        return HeapMeasurement(None, None, math.nan, "no particles on the disc", heap_shape="none")
    d_mm = 2e3 * float(np.median(radii))
    profile = heap_profile(centres, radii, pixel_mm=pixel_mm, azimuths_deg=tuple(azimuths_deg), base_z=0.0)
    try:
        best = gaussian_aor(profile, per_flank=per_flank, inside_only=False)
        error = None
    except (InputError, RuntimeError, ValueError) as exc:
        best, error = None, f"Gaussian fit failed: {exc}"
    refusal = gaussian_refusal(profile, best) if best is not None else None
    fit = best if refusal is None else None
    if refusal is not None:
        error = f"Gaussian fit failed: {refusal}"
    infl_h = min(y for _, y in best.inflection_mm) if best is not None else math.nan
    try:
        hd = float(height_diameter_aor(profile))
    except (InputError, RuntimeError, ValueError):
        hd = math.nan
    edges = profile_edges(profile, d_mm) if len(profile) else (math.nan, math.nan)
    cut = min(edges) > max(2.0 * d_mm, 0.25 * profile.height_mm) if len(profile) else False
    if disc_diameter is not None and len(profile):
        cut = cut and profile.base_width_mm >= disc_diameter * 1e3 - 2.0 * d_mm
    line_profile = profile
    shape, fallback, note = "heap", None, None
    if fit is None and error is not None and "flat" in error:
        shape = "flat"
    elif cut and (fit is None or min(edges) >= infl_h):
        shape, fallback = "truncated_above_inflection", "line_fit"
        infl = ("the Gaussian fit refuses it" if fit is None else
                f"the fit's inflection points at {infl_h:.1f} mm")
        error = (f"the disc rim cuts the heap above its inflection points (the profile ends "
                 f"{edges[0]:.1f} mm and {edges[1]:.1f} mm high; {infl}): the Gaussian angle "
                 "is undefined, the line fit is the fallback")
        fit = None
        keep = (profile.x_mm > profile.x_mm[0] + d_mm) & (profile.x_mm < profile.x_mm[-1] - d_mm)
        line_profile = Profile(profile.x_mm[keep], profile.y_mm[keep])
    elif hd > TOWER_HD_DEG or (fit is None and hd > STEEP_HD_DEG):
        shape = "tower"
        why = (f"height/diameter {hd:.1f}° is above {TOWER_HD_DEG:.0f}°" if hd > TOWER_HD_DEG
               else f"the Gaussian fit refuses it (height/diameter {hd:.1f}°)")
        note = f"heap_shape tower: {why}; a column, not a heap the Gaussian method describes"
    elif fit is None:
        shape = "dome"
        best_txt = ("" if best is None else
                    f"; the best Gaussian has its asymptote at y0 = {best.y0:.1f} mm and its "
                    f"inflection points at x = {best.inflection_mm[0][0]:.1f} and "
                    f"{best.inflection_mm[1][0]:.1f} mm, {infl_h:.1f} mm high "
                    f"({infl_h / profile.height_mm:.0%} of the crest; 61 % for a Gaussian "
                    "heap standing on the disc): the cap of a taller Gaussian")
        note = (f"heap_shape dome: the Gaussian fit refuses a heap the rim does not cut "
                f"({profile.height_mm / d_mm:.1f} sphere diameters high, height/diameter "
                f"{hd:.1f}°): no inflection point inside its profile where a Gaussian heap has "
                f"one, it is convex down to its foot{best_txt}")
    try:
        # on a cut heap: what is left of the flanks, from the cut up to 90 % of the height
        line = line_fit_aor(line_profile, height_range=(0.2, 0.9) if fallback else (0.2, 0.8))
    except (InputError, RuntimeError, ValueError) as exc:
        line, line_error = None, str(exc)
    if note is not None:
        note += (" (height/diameter and line fit recorded)" if line is not None else
                 f" (height/diameter recorded; no line fit: {line_error})")
    return HeapMeasurement(profile, fit, hd, error, line, heap_shape=shape, fallback=fallback,
                           edge_mm=edges, note=note,
                           refused_fit=best if (fit is None and refusal is not None) else None)


def gaussian_refusal(profile, fit) -> str | None:
    """Why a Gaussian fit does not describe a heap standing on the base, or None if it does.

    Refused: an inflection point outside the profile (the angle would be read off the model
    where there is no heap), or inflection points lower than ``DOME_INFLECTION_FRACTION`` of
    the crest height (a Gaussian on the base has them at e^(-1/2) = 61 %; lower ones mean an
    asymptote far below the base, the cap of a taller Gaussian: a dome).
    """
    (xl, yl), (xr, yr) = fit.inflection_mm
    x0, x1 = float(profile.x_mm[0]), float(profile.x_mm[-1])
    if xl < x0 or xr > x1:
        return ("Gaussian fit puts an inflection point outside the profile "
                f"({xl:.3g}..{xr:.3g} mm vs {x0:.3g}..{x1:.3g} mm): not a heap-shaped profile")
    h = min(yl, yr)
    if h < DOME_INFLECTION_FRACTION * profile.height_mm:
        return (f"Gaussian fit puts its inflection points {h:.1f} mm high, "
                f"{h / profile.height_mm:.0%} of the crest (below "
                f"{DOME_INFLECTION_FRACTION:.0%}; 61 % for a Gaussian heap on the base): its "
                f"asymptote y0 = {fit.y0:.1f} mm lies far below the base, not a heap-shaped profile")
    return None


def plot_heap_side(centres: np.ndarray, radii: np.ndarray, measurement: HeapMeasurement, path,
                   *, disc_diameter: float, title: str | None = None) -> None:
    """Side view (along y) of the heap's spheres with the averaged profile, the Gaussian fit
    (drawn by the fit's own :meth:`~demcal.aor.GaussianAoR.evaluate`, so per-flank fits show
    as fitted) and its inflection tangents drawn over it (mm)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection

    c = np.asarray(centres) * 1e3
    r = np.asarray(radii) * 1e3
    x0 = float(c[:, 0].mean()) if len(c) else 0.0
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    if len(c):
        order = np.argsort(c[:, 1])  # far spheres first
        ec = EllipseCollection(2 * r[order], 2 * r[order], 0.0, units="xy",
                               offsets=np.column_stack([c[order, 0] - x0, c[order, 2]]),
                               offset_transform=ax.transData, cmap="copper",
                               edgecolors="none", alpha=0.9)
        ec.set_array(c[order, 1])
        ax.add_collection(ec)
    half = disc_diameter * 1e3 / 2
    ax.plot([-half - x0, half - x0], [0, 0], color="0.3", lw=3, solid_capstyle="butt", label="disc")
    prof, fit = measurement.profile, measurement.fit
    if prof is not None:
        ax.plot(prof.x_mm, prof.y_mm, color="tab:blue", lw=1.2, label="profile (azimuth mean)")
    if fit is not None:
        xs = np.linspace(float(prof.x_mm.min()), float(prof.x_mm.max()), 400)
        ax.plot(xs, fit.evaluate(xs), color="tab:red", lw=1.5,
                label=f"Gaussian fit, R² = {fit.r_squared:.3f}")
        for (xi, yi), slope, ang, sign in zip(fit.inflection_mm, fit.slopes,
                                              (fit.left_deg, fit.right_deg), (-1, 1)):
            dx = np.array([-0.35, 0.35]) * fit.w
            ax.plot(xi + dx, yi + slope * dx, color="k", lw=1, ls="--")
            ax.annotate(f"{ang:.1f}°", (xi, yi), textcoords="offset points",
                        xytext=(sign * 14, 6), ha="center", fontsize=9)
    refused = measurement.refused_fit
    if refused is not None and prof is not None:
        xs = np.linspace(float(prof.x_mm.min()), float(prof.x_mm.max()), 400)
        (xl, _), (xr, _) = refused.inflection_mm
        ax.plot(xs, refused.evaluate(xs), color="tab:red", lw=1, ls=":",
                label=f"best Gaussian (refused), inflections at {xl:.0f} / {xr:.0f} mm")
    line = measurement.line_fit
    if line is not None:
        for (x0s, x1s), (slope, icpt), lab in ((line.left_segment_mm, line.left_line, f"line fit {line.angle_deg:.1f}°"),
                                                (line.right_segment_mm, line.right_line, None)):
            if math.isfinite(slope):
                xs = np.array([x0s, x1s])
                ax.plot(xs, slope * xs + icpt, color="tab:green", lw=1.5, label=lab)
    ax.set_aspect("equal")
    ax.set_xlim(-half * 1.25, half * 1.25)
    top = max(float((c[:, 2] + r).max()) if len(c) else 1.0, 1.0)
    ax.set_ylim(-0.08 * half, top * 1.3 + 2)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    if fit is not None:
        head = f"AoR {fit.angle_deg:.1f}° (left {fit.left_deg:.1f}°, right {fit.right_deg:.1f}°)"
        if measurement.heap_shape == "tower":
            head += ", heap_shape tower"
    elif measurement.heap_shape == "truncated_above_inflection":
        head = "cut above its inflection points" + (
            f": line fit {line.angle_deg:.1f}° (fallback)" if line is not None else "")
    elif measurement.heap_shape in ("tower", "dome"):
        head = measurement.heap_shape + (f": height/diameter {measurement.height_diameter_deg:.1f}°"
                                         if math.isfinite(measurement.height_diameter_deg) else "")
    else:
        head = measurement.error or "no fit"
    ax.set_title(f"{title}: {head}" if title else head, fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ---------------------------------------------------------------------------- running

def bond_number(cfg: ReposeConfig) -> dict[str, float]:
    """Bond numbers Bo = F_c/(m g) of the mean sphere, particle-particle and particle-steel
    (:func:`demcal.dem.bond.bond_numbers`); F_c is the largest tension of the configured
    normal law (3πγR* for JKR, 0 for Hertz)."""
    from demcal.dem.bond import bond_numbers, normal_law_pull_off
    from demcal.dem.materials import effective_youngs_modulus

    mat, steel = cfg.material.to_engine(), cfg.steel.to_engine()
    normal = cfg.contact_model().normal
    r = cfg.particles.radius_mean
    e_eff = {r / 2.0: effective_youngs_modulus(mat, mat), r: effective_youngs_modulus(mat, steel)}

    def pull_off(gamma: float, r_eff: float) -> float:
        return normal_law_pull_off(normal, gamma, r_eff, e_eff[r_eff])

    return bond_numbers(r, mat.density, cfg.particle_particle.surface_energy,
                        cfg.particle_steel.surface_energy, pull_off=pull_off).as_dict()



def run_repose(config: ReposeConfig, out_dir, progress: bool = False) -> ReposeResult:
    """Run the AoR test of ``config`` and measure it; write everything to ``out_dir``.

    Files: ``result.json`` (inputs, seed, code version, every figure; the contract keys
    ``aor``, ``n_particles``, ``stopped_because``, ``simulated_time_s``, ``wall_time_s``),
    ``heap_side.png`` (spheres + fit), ``profile_fit.png`` (the estimator's plot),
    ``final_state.npz`` (centres and radii of the remaining spheres, m), and the engine's
    trajectory (``trajectory.npz``, ``vtk/`` for ParaView) when ``run.output_every`` is set.
    """
    import demcal
    from demcal.aor import plot_profile_fit

    if not isinstance(config, ReposeConfig):
        raise TypeError("run_repose needs a ReposeConfig (see demcal.config.repose.build_config)")
    cfg = config
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    pour = simulate_pour(cfg, out if cfg.run.output_every is not None else None, progress=progress)
    centres, radii = pour.position, pour.radius
    on_disc, in_funnel = heap_selection(cfg, centres, radii)
    m = measure_heap(centres[on_disc], radii[on_disc], pixel_mm=cfg.measurement.pixel_mm,
                     azimuths_deg=cfg.measurement.azimuths_deg, per_flank=cfg.measurement.per_flank,
                     disc_diameter=cfg.disc.diameter)
    np.savez_compressed(out / "final_state.npz", position=centres, radius=radii, on_disc=on_disc,
                        time=pour.simulated_time_s)
    files = {"final_state": "final_state.npz", "heap_side_png": "heap_side.png"}
    label = (f"{cfg.preset or 'custom'} preset, seed {cfg.particles.seed}, "
             f"t = {pour.simulated_time_s:.2f} s")
    plot_heap_side(centres[on_disc], radii[on_disc], m, out / "heap_side.png",
                   disc_diameter=cfg.disc.diameter, title=label)
    if m.fit is not None:
        plot_profile_fit(m.profile, m.fit, out / "profile_fit.png", title=label)
        files["profile_fit_png"] = "profile_fit.png"
    if (out / "trajectory.npz").is_file():
        files["trajectory"] = "trajectory.npz"
    if (out / "vtk").is_dir():
        files["vtk"] = "vtk/"
    wall = time.perf_counter() - t0

    fit = m.fit
    nan = math.nan
    heap_h = float(np.max(m.profile.y_mm)) if m.profile is not None and len(m.profile.y_mm) else nan
    res = ReposeResult(
        angle_deg=fit.angle_deg if fit else nan, left_deg=fit.left_deg if fit else nan,
        right_deg=fit.right_deg if fit else nan, r_squared=fit.r_squared if fit else nan,
        height_diameter_deg=m.height_diameter_deg, heap_height_mm=heap_h,
        line_fit_deg=float(m.line_fit.angle_deg) if m.line_fit is not None else nan,
        n_particles=pour.n_particles, n_heap=int(on_disc.sum()), n_removed=pour.n_removed,
        n_in_funnel=int(in_funnel.sum()), stopped_because=pour.stopped_because,
        settled_time_s=pour.settled_since, simulated_time_s=pour.simulated_time_s,
        wall_time_s=wall, steps=pour.steps, dt_s=pour.dt, seed=cfg.particles.seed,
        n_inserted=pour.n_inserted, out_dir=str(out), files=files, heap_shape=m.heap_shape,
        engine_runs=pour.engine_runs, bond_number=bond_number(cfg),
    )
    notes = list(pour.warnings)
    if pour.feed_stop_reason == "the heap's foot reached the disc rim":
        notes.append(f"feeding stopped at t = {pour.feed_stopped_s:.3f} s after {pour.n_inserted} of "
                     f"{pour.n_particles} particles: the heap's foot reached the disc rim "
                     "(particles.stop_feed = \"rim\")")
    elif pour.n_inserted < pour.n_particles:
        notes.append(f"only {pour.n_inserted} of {pour.n_particles} particles got into the funnel "
                     "(the feed zone stayed full: feed_rate above what the outlet passes, or t_end too short)")
    if res.n_in_funnel:
        notes.append(f"{res.n_in_funnel} particles still in the funnel (outlet jammed or t_end too short)")
    if m.error:
        notes.append(m.error)
    if m.note:
        notes.append(m.note)
    res.notes = notes
    record = {
        "aor": res.aor_dict(),
        "n_particles": res.n_particles,
        "stopped_because": res.stopped_because,
        "simulated_time_s": res.simulated_time_s,
        "wall_time_s": res.wall_time_s,
        "settled_time_s": res.settled_time_s,
        "height_diameter_deg": res.height_diameter_deg,
        "line_fit": ({"angle_deg": m.line_fit.angle_deg, "left_deg": m.line_fit.left_deg,
                      "right_deg": m.line_fit.right_deg,
                      "r_squared": [m.line_fit.left_r_squared, m.line_fit.right_r_squared]}
                     if m.line_fit is not None else None),
        "heap_height_mm": res.heap_height_mm,
        "heap_shape": m.heap_shape,
        "fallback": ({"method": m.fallback, "angle_deg": m.line_fit.angle_deg}
                     if m.fallback and m.line_fit is not None else None),
        "profile_edge_mm": list(m.edge_mm),
        "bond_number": res.bond_number,
        "fit": ({"y0": fit.y0, "A": fit.A, "xc": fit.xc, "w": fit.w, "stderr": dict(fit.stderr)}
                if fit else None),
        # the best Gaussian of a heap whose fit was refused (its y0 and inflection points say why)
        "refused_fit": ({"y0": rf.y0, "A": rf.A, "xc": rf.xc, "w": rf.w,
                         "inflection_mm": [list(p) for p in rf.inflection_mm]}
                        if (rf := m.refused_fit) is not None else None),
        "n_heap": res.n_heap,
        "n_removed": res.n_removed,
        "n_in_funnel": res.n_in_funnel,
        "n_inserted": pour.n_inserted,
        "feed_stopped_s": pour.feed_stopped_s,
        "feed_stop_reason": pour.feed_stop_reason,
        "jammed": bool(res.n_in_funnel > 0 and res.settled_time_s is not None),
        "steps": res.steps,
        "dt_s": res.dt_s,
        "particle_steps": pour.particle_steps,
        "particle_steps_per_s": (pour.particle_steps / pour.engine_wall_time_s
                                 if pour.engine_wall_time_s > 0 else None),
        "engine_wall_time_s": pour.engine_wall_time_s,
        "engine_profile_s": pour.engine_profile_s,
        "engine_runs": pour.engine_runs,
        "seed": res.seed,
        "rolling_model": cfg.contact_model().rolling,
        "code_version": demcal.__version__,
        "config": cfg.model_dump(),
        "kinetic_energy_history": pour.kinetic_energy_history,
        "files": files,
        "notes": notes,
    }
    write_result_json(out / "result.json", record)
    res.files["result"] = "result.json"
    return res


def result_summary(res: ReposeResult) -> dict:
    """The figures of a run as a flat JSON-ready dict (what ``demcal repose --json`` prints)."""
    d = asdict(res)
    d["aor"] = res.aor_dict()
    return to_jsonable(d)
