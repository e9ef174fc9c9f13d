"""A test's result: the record every heap test shares, its summary, its Bond numbers.

:class:`InstrumentResult` holds what every test reports (the Gaussian angle and its
flanks, height/diameter, the line fit, the spheres, the run's stop and time, the seed);
a test subclasses it with its own figures. :func:`heap_record` and :func:`run_record`
give the keys of ``result.json`` that every heap test writes alike; :func:`result_summary`
is the flat summary of any result (what ``--json`` prints and the run store keeps).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from demcal.jsonio import to_jsonable


@dataclass(kw_only=True)
class InstrumentResult:
    """What every test's run reports (angles in degrees, times in s, counts of spheres)."""

    angle_deg: float                 # Gaussian method, mean of the flanks
    left_deg: float
    right_deg: float
    r_squared: float
    height_diameter_deg: float       # arctan(2H/D)
    line_fit_deg: float              # straight lines on each flank, 20-80 % of the height
    heap_height_mm: float
    n_particles: int                 # spheres of the run
    n_heap: int                      # spheres in the heap at the end
    n_removed: int                   # left the box (fell off the base)
    stopped_because: str             # "settled" or "t_end"
    settled_time_s: float | None     # start of the final quiet interval, if settled
    simulated_time_s: float
    wall_time_s: float
    steps: int
    dt_s: float
    seed: int
    heap_shape: str = "heap"         # heap | truncated_above_inflection | tower | dome | flat | none
    bond_number: dict[str, float] = field(default_factory=dict)  # Bo of the mean sphere (pp, pw)
    notes: list[str] = field(default_factory=list)  # jams, failed fits, engine warnings
    out_dir: str | None = None
    files: dict[str, str] = field(default_factory=dict)

    def aor_dict(self) -> dict[str, float]:
        return {"angle_deg": self.angle_deg, "left_deg": self.left_deg,
                "right_deg": self.right_deg, "r_squared": self.r_squared}


def start_run(config, expected: type, entry: str, out_dir) -> tuple[Path, float]:
    """The output folder of a test's run (created) and its start (``time.perf_counter``);
    a ``config`` that is not the test's validated model is a TypeError (a library caller's
    mistake: build it with the model's module's ``build_config``)."""
    if not isinstance(config, expected):
        raise TypeError(f"{entry} needs a {expected.__name__} (see {expected.__module__}.build_config)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return out, time.perf_counter()


def result_summary(res: InstrumentResult) -> dict:
    """The figures of a run as a flat JSON-ready dict (what ``--json`` prints)."""
    d = asdict(res)
    d["aor"] = res.aor_dict()
    return to_jsonable(d)


def fit_figures(m) -> dict:
    """The measurement's angles for an :class:`InstrumentResult` (NaN where none)."""
    fit, nan = m.fit, float("nan")
    return dict(angle_deg=fit.angle_deg if fit else nan, left_deg=fit.left_deg if fit else nan,
                right_deg=fit.right_deg if fit else nan, r_squared=fit.r_squared if fit else nan,
                height_diameter_deg=m.height_diameter_deg,
                line_fit_deg=float(m.line_fit.angle_deg) if m.line_fit is not None else nan,
                heap_height_mm=(float(np.max(m.profile.y_mm))
                                if m.profile is not None and len(m.profile.y_mm) else nan),
                heap_shape=m.heap_shape)


def heap_record(res: InstrumentResult, m) -> dict:
    """The ``result.json`` keys of a measured heap (:class:`~demcal.scenes.repose_measure.
    HeapMeasurement` ``m``): the contract's ``aor``, height/diameter, the line fit, the
    heap's shape, the fallback, the height, the Bond numbers and the Gaussian fit."""
    fit, line = m.fit, m.line_fit
    return {
        "aor": res.aor_dict(),
        "height_diameter_deg": res.height_diameter_deg,
        "line_fit": ({"angle_deg": line.angle_deg, "left_deg": line.left_deg,
                      "right_deg": line.right_deg,
                      "r_squared": [line.left_r_squared, line.right_r_squared]}
                     if line is not None else None),
        "heap_shape": m.heap_shape,
        "fallback": ({"method": m.fallback, "angle_deg": line.angle_deg}
                     if m.fallback and line is not None else None),
        "heap_height_mm": res.heap_height_mm,
        "bond_number": res.bond_number,
        "fit": ({"y0": fit.y0, "A": fit.A, "xc": fit.xc, "w": fit.w, "stderr": dict(fit.stderr)}
                if fit else None),
    }


def run_record(res: InstrumentResult, cfg, run) -> dict:
    """The ``result.json`` keys of the run itself: counts, stop, times, the engine's
    accounts (``run``: a pour or lift with ``particle_steps``, ``engine_wall_time_s``,
    ``engine_profile_s``, ``sleep``, ``kinetic_energy_history``), seed, rolling model, code version,
    the whole config, files and notes."""
    import demcal

    return {
        "n_particles": res.n_particles,
        "n_heap": res.n_heap,
        "n_removed": res.n_removed,
        "stopped_because": res.stopped_because,
        "settled_time_s": res.settled_time_s,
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
        "kinetic_energy_history": run.kinetic_energy_history,
        "files": res.files,
        "notes": res.notes,
    }


def bond_number(cfg) -> dict[str, float]:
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
