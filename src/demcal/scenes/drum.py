"""The rotating-drum test (docs/drum.md, "2. Simulation"): the entry point and the outputs.

:func:`run_drum` runs the DEM part (:mod:`demcal.scenes.drum_spin`: fill, spin up, render
the window's views along the axis), measures the views exactly as photos of a GranuDrum
(:func:`demcal.aor.drum_measure.measure_drum`: the dynamic angle of the central chord, the
cohesive index σ_f, the mean free surface) and writes ``result.json``, ``drum_side.png``
(the first view with the measurement, and each frame's angle:
:func:`demcal.aor.drum_plot.plot_drum`), ``drum_window.gif`` (the window's views, real time
up to 25 frames/s) and ``final_state.npz``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from demcal.config.drum import DrumConfig
from demcal.dem.io import write_result_json
from demcal.scenes.drum_spin import DrumOutcome, simulate_drum
from demcal.scenes.instrument.record import bond_number, result_summary  # noqa: F401  (re-exported)

__all__ = ["DrumResult", "result_summary", "run_drum", "SLIP_RATIO"]

#: Below this mean Ω_bed/Ω the bed is noted as slipping on the bore (a rolling bed turns
#: at ≈ 0.9-1.1 of the drum's speed: docs/drum.md, the quick runs).
SLIP_RATIO = 0.5


@dataclass(kw_only=True)
class DrumResult:
    """Outcome of one drum run (angles in degrees, lengths in mm, times in s)."""

    drum_angle_deg: float            # mean over the window's frames of the chord angle
    drum_angle_sd_deg: float | None  # sd over the frames
    cohesive_index_mm: float | None  # σ_f (the response ``cohesive_index``)
    cohesive_index_px: float | None
    cohesive_index_rel: float | None  # σ_f / D
    n_frames: int
    n_measured: int
    bed_rotation_ratio: float        # mean over the frames of Ω_bed / Ω (1: a rigid bed)
    froude: float                    # ω² R / g
    n_particles: int
    n_removed: int
    simulated_time_s: float
    wall_time_s: float
    steps: int
    dt_s: float
    seed: int
    bond_number: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    out_dir: str | None = None
    files: dict[str, str] = field(default_factory=dict)

    def aor_dict(self) -> dict[str, float]:
        """The drum's angle under the shared ``aor`` key of a summary."""
        return {"angle_deg": self.drum_angle_deg}


def run_drum(config: DrumConfig, out_dir, progress: bool = False) -> DrumResult:
    """Run the drum test of ``config``, measure the window, write ``out_dir``.

    Files: ``result.json``, ``drum_side.png``, ``drum_window.gif``, ``final_state.npz``
    (centres, radii, velocities of the spheres at the end, m, m/s) and, with
    ``run.output_every``, the trajectory (``trajectory.npz``).
    """
    from demcal.aor.drum_frames import write_gif
    from demcal.aor.drum_measure import measure_drum
    from demcal.aor.drum_plot import plot_drum
    from demcal.errors import InputError

    if not isinstance(config, DrumConfig):
        raise TypeError("run_drum needs a DrumConfig (demcal.config.drum.build_config)")
    cfg, d = config, config.drum
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    run: DrumOutcome = simulate_drum(cfg, out if cfg.run.output_every is not None else None,
                                 progress=progress)
    notes = list(run.warnings)
    files: dict[str, str] = {}
    meas, rec = None, None
    if run.frames:
        try:
            meas = measure_drum(run.frames, circle=run.circle, drum_diameter_mm=d.diameter * 1e3,
                                chord_fraction=d.chord_fraction, index_fraction=d.index_fraction)
        except InputError as exc:
            notes.append(f"the views could not be measured: {exc}")
    else:
        notes.append("no frame in the window (run.t_end came first)")
    if meas is not None:
        rec = meas.to_record()
        notes += [f"frame {i}: {e}" for i, e in meas.frame_errors]
        label = (f"drum, {cfg.preset or 'custom'} preset, {d.speed_rpm:g} rpm, seed "
                 f"{cfg.particles.seed}, window {run.window_start_s:.2f}-"
                 f"{run.simulated_time_s:.2f} s")
        plot_drum(meas, run.frames[0], out / "drum_side.png", title=label)
        files["drum_side_png"] = "drum_side.png"
    if run.frames:
        write_gif(out / "drum_window.gif", run.frames,
                  fps=min(25.0, 1.0 / cfg.run.frame_interval))
        files["animation"] = "drum_window.gif"
    np.savez_compressed(out / "final_state.npz", position=run.position, radius=run.radius,
                        velocity=run.velocity, angular_velocity=run.angular_velocity,
                        time=run.simulated_time_s)
    files["final_state"] = "final_state.npz"
    if (out / "trajectory.npz").is_file():
        files["trajectory"] = "trajectory.npz"
    wall = time.perf_counter() - t0
    rot = [r for _, r in run.bed_rotation if math.isfinite(r)]
    if rot and float(np.mean(rot)) < SLIP_RATIO:
        notes.append(f"the bed turns at {float(np.mean(rot)):.3f} of the drum's speed: it slips "
                     "on the bore instead of flowing (with cohesion, rolling type A brakes a "
                     "bed's solid-body rotation: docs/drum.md); its angle is not a dynamic angle")
    nan = float("nan")
    res = DrumResult(
        drum_angle_deg=meas.angle_deg if meas is not None else nan,
        drum_angle_sd_deg=meas.angle_sd_deg if meas is not None else None,
        cohesive_index_mm=meas.cohesive_index_mm if meas is not None else None,
        cohesive_index_px=meas.cohesive_index_px if meas is not None else None,
        cohesive_index_rel=meas.cohesive_index_rel if meas is not None else None,
        n_frames=len(run.frames), n_measured=int(meas.angles_deg.size) if meas else 0,
        bed_rotation_ratio=float(np.mean(rot)) if rot else nan, froude=d.froude,
        n_particles=run.n_particles, n_removed=run.n_removed,
        simulated_time_s=run.simulated_time_s, wall_time_s=wall, steps=run.steps, dt_s=run.dt,
        seed=cfg.particles.seed, bond_number=bond_number(cfg), notes=notes, out_dir=str(out),
        files=files)
    import demcal

    record = {
        "scene": "drum",
        "drum_angle_deg": res.drum_angle_deg,
        "drum_angle_sd_deg": res.drum_angle_sd_deg,
        "cohesive_index_mm": res.cohesive_index_mm,
        "cohesive_index_px": res.cohesive_index_px,
        "cohesive_index_rel": res.cohesive_index_rel,
        "profile": ({"x_mm": rec["profile"].get("x_mm"), "h_mm": rec["profile"].get("h_mm")}
                    if rec is not None else None),
        "measurement": rec,
        "drum": {"diameter_mm": d.diameter * 1e3, "depth_mm": d.depth * 1e3,
                 "fill_fraction": d.fill_fraction, "speed_rpm": d.speed_rpm,
                 "omega_rad_s": d.omega, "wall_speed_m_s": d.omega * d.diameter / 2,
                 "froude": d.froude, "end_walls": "steel discs turning with the drum"},
        "window": {"start_s": run.window_start_s, "end_s": run.simulated_time_s,
                   "frame_times_s": run.frame_times_s,
                   "px_per_mm": d.view_px_per_mm},
        "bed_rotation_ratio": res.bed_rotation_ratio,
        "bed_rotation": run.bed_rotation,
        "bond_number": res.bond_number,
        "n_particles": res.n_particles,
        "n_removed": res.n_removed,
        "simulated_time_s": res.simulated_time_s,
        "wall_time_s": res.wall_time_s,
        "steps": res.steps,
        "dt_s": res.dt_s,
        "dt_rayleigh_fraction": cfg.run.dt_rayleigh_fraction,
        "particle_steps": run.particle_steps,
        "engine_wall_time_s": run.engine_wall_time_s,
        "engine_profile_s": run.engine_profile_s,
        "sleep": run.sleep,
        "seed": res.seed,
        "rolling_model": cfg.contact_model().rolling,
        "code_version": demcal.__version__,
        "config": cfg.model_dump(),
        "files": files,
        "notes": notes,
    }
    write_result_json(out / "result.json", record)
    res.files["result"] = "result.json"
    return res
