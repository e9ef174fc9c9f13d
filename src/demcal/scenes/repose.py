"""The angle-of-repose test in DEM (DESIGN §4): the entry point and the outputs.

:func:`run_repose` is the library entry point (the CLI and the calibration campaign call
it): it runs the pour (:mod:`demcal.scenes.repose_pour`), measures the heap
(:mod:`demcal.scenes.repose_measure`), and writes the outputs: ``result.json`` (the
instrument layer's record, :mod:`demcal.scenes.instrument.record`, with the funnel's own
keys), the side view of the heap with its fit (``heap_side.png``) and ``profile_fit.png``,
``final_state.npz``, and the trajectory (``trajectory.npz``, ``vtk/``) when
``run.output_every`` is set.

The names of the pour and the measurement are re-exported here (``simulate_pour``,
``measure_heap``, ...), as before the split.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from demcal.config.repose import ReposeConfig
from demcal.dem.io import write_result_json
from demcal.scenes.instrument.figure import measure_and_draw, measure_selected, plot_heap_side  # noqa: F401
from demcal.scenes.instrument.record import (  # noqa: F401  (result_summary, bond_number: re-exported)
    InstrumentResult, bond_number, fit_figures, heap_record, result_summary, run_record, start_run)

from demcal.scenes.repose_measure import (  # noqa: F401  (re-exported, see the docstring)
    DOME_INFLECTION_FRACTION,
    HEAP_SHAPES,
    STEEP_HD_DEG,
    TOWER_HD_DEG,
    HeapMeasurement,
    gaussian_refusal,
    heap_result_keys,
    heap_selection,
    measure_heap,
    profile_edges,
)
from demcal.scenes.repose_pour import (  # noqa: F401  (re-exported, see the docstring)
    DROP_OUT_DEPTH,
    REST_SPEED,
    Pour,
    SettledCriterion,
    build_simulation,
    build_walls,
    domain_box,
    feed_zone,
    funnel_frustum,
    initial_particles,
    make_simulation,
    particle_radii,
    rim_occupancy,
    simulate_pour,
    time_step,
)


@dataclass(kw_only=True)
class ReposeResult(InstrumentResult):
    """Outcome of one AoR run (:class:`~demcal.scenes.instrument.record.InstrumentResult`
    and the funnel's own counts)."""

    n_in_funnel: int                 # still above the outlet at the end
    n_inserted: int = 0              # got into the funnel (factory; = n_particles normally)
    engine_runs: int = 1
    bulk_density_kg_m3: float | None = None  # heap mass / volume of revolution under the profile
    profile: dict | None = None      # {"x_mm", "y_mm"}: centred on the crest, y above the disc


def probe_records(cfg: ReposeConfig, pour: Pour, final_profile: dict | None) -> list[dict]:
    """The ``settle_probes`` of ``result.json``: each probe's heap (``run.settle_probes``)
    measured as the run's own heap is, with what stopping there would have cost and
    ``profile_rms_mm``, the RMS vertical distance from the final heap's profile
    (:func:`demcal.aor.profile_compare.profile_rms_mm`, both centred on their crests)."""
    from demcal.aor.profile_compare import profile_rms_mm

    out = []
    for snap in pour.settle_probes:
        on_disc, _ = heap_selection(cfg, snap.position, snap.radius)
        m = measure_selected(cfg, snap.position, snap.radius, on_disc,
                             base_diameter=cfg.disc.diameter, density=cfg.material.density)
        fig, prof = fit_figures(m), heap_result_keys(m)["profile"]
        try:
            rms = (profile_rms_mm(prof, final_profile)
                   if prof is not None and final_profile is not None else None)
        except ValueError:
            rms = None
        out.append({"hold_s": snap.hold_s, "scope": snap.scope, "time_s": snap.time_s,
                    "settled_since_s": snap.settled_since_s, "steps": snap.steps,
                    "particle_steps": snap.particle_steps,
                    "engine_wall_time_s": snap.engine_wall_time_s, "n_heap": int(on_disc.sum()),
                    "angle_deg": fig["angle_deg"], "r_squared": fig["r_squared"],
                    "height_diameter_deg": fig["height_diameter_deg"],
                    "line_fit_deg": fig["line_fit_deg"], "heap_shape": fig["heap_shape"],
                    "profile_rms_mm": rms})
    return out


def run_repose(config: ReposeConfig, out_dir, progress: bool = False) -> ReposeResult:
    """Run the AoR test of ``config`` and measure it; write everything to ``out_dir``.

    Files: ``result.json`` (inputs, seed, code version, every figure; the contract keys
    ``aor``, ``n_particles``, ``stopped_because``, ``simulated_time_s``, ``wall_time_s``),
    ``heap_side.png`` (spheres + fit), ``profile_fit.png`` (the estimator's plot),
    ``final_state.npz`` (centres and radii of the remaining spheres, m), and the engine's
    trajectory (``trajectory.npz``, ``vtk/`` for ParaView) when ``run.output_every`` is set.
    """
    from demcal.aor import plot_profile_fit

    cfg = config
    out, t0 = start_run(config, ReposeConfig, "run_repose", out_dir)

    pour = simulate_pour(cfg, out if cfg.run.output_every is not None else None, progress=progress)
    centres, radii = pour.position, pour.radius
    on_disc, in_funnel = heap_selection(cfg, centres, radii)
    label = (f"{cfg.preset or 'custom'} preset, seed {cfg.particles.seed}, "
             f"t = {pour.simulated_time_s:.2f} s")
    m, files = measure_and_draw(cfg, centres, radii, on_disc, out, base_diameter=cfg.disc.diameter,
                                label=label, mask_name="on_disc", time_s=pour.simulated_time_s,
                                density=cfg.material.density)
    if m.fit is not None:
        plot_profile_fit(m.profile, m.fit, out / "profile_fit.png", title=label)
        files["profile_fit_png"] = "profile_fit.png"
    if (out / "trajectory.npz").is_file():
        files["trajectory"] = "trajectory.npz"
    if (out / "vtk").is_dir():
        files["vtk"] = "vtk/"
    wall = time.perf_counter() - t0

    res = ReposeResult(
        **fit_figures(m), n_particles=pour.n_particles, n_heap=int(on_disc.sum()),
        n_removed=pour.n_removed, n_in_funnel=int(in_funnel.sum()),
        stopped_because=pour.stopped_because, settled_time_s=pour.settled_since,
        simulated_time_s=pour.simulated_time_s, wall_time_s=wall, steps=pour.steps,
        dt_s=pour.dt, seed=cfg.particles.seed, n_inserted=pour.n_inserted, out_dir=str(out),
        files=files, engine_runs=pour.engine_runs, bond_number=bond_number(cfg),
    )
    heap_keys = heap_result_keys(m)
    res.bulk_density_kg_m3, res.profile = heap_keys["bulk_density_kg_m3"], heap_keys["profile"]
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
        **heap_record(res, m),
        **run_record(res, cfg, pour),
        "profile_edge_mm": list(m.edge_mm),
        **heap_keys,
        # the best Gaussian of a heap whose fit was refused (its y0 and inflection points say why)
        "refused_fit": ({"y0": rf.y0, "A": rf.A, "xc": rf.xc, "w": rf.w,
                         "inflection_mm": [list(p) for p in rf.inflection_mm]}
                        if (rf := m.refused_fit) is not None else None),
        "n_in_funnel": res.n_in_funnel,
        "n_inserted": pour.n_inserted,
        "feed_stopped_s": pour.feed_stopped_s,
        "feed_stop_reason": pour.feed_stop_reason,
        "jammed": bool(res.n_in_funnel > 0 and res.settled_time_s is not None),
        "particle_steps_per_s": (pour.particle_steps / pour.engine_wall_time_s
                                 if pour.engine_wall_time_s > 0 else None),
        "engine_runs": pour.engine_runs,
    }
    if cfg.run.settle_probes:
        record["settle_probes"] = probe_records(cfg, pour, heap_keys["profile"])
    write_result_json(out / "result.json", record)
    res.files["result"] = "result.json"
    return res
