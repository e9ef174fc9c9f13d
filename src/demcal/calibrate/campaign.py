"""The calibration pipeline (docs/design.md §2): one campaign file → calibrated parameters.

Two strategies share the scene, the run store, the resume and the report:

- ``strategy = "study"`` (default), the study's: target AoR (given | photos | moisture) →
  Plackett-Burman screening → runs → screening analysis → Box-Behnken on the significant
  factors → runs → quadratic response surface → desirability optimizer → verification runs
  of the top solutions → report.
- ``strategy = "bayes"``: a sequential Gaussian-process design aimed at the target(s)
  (:mod:`demcal.calibrate.bayes`).

Resumable by construction: every design is a deterministic function of the campaign file
(design seeds are fixed), every DEM run is looked up in the run store before it is started,
and the analysis is recomputed from the stored results. Calling :func:`run_campaign` again
on the same folder reuses every finished run and runs only what is missing.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from demcal.calibrate.lock import OutDirLock
from demcal.calibrate.runner import Executor, RunSpec, open_executor, run_batch
from demcal.calibrate.store import RunStore
from demcal.calibrate.store import code_version as store_code_version
from demcal.config.campaign import (CampaignConfig, Target, load_campaign, resolve_path, scene_responses,
                                    scene_settings, target_labels, target_response)
from demcal.errors import InputError

RESPONSE = "aor_deg"   # the response column of every design table (the campaign's response)


@dataclass
class StageRuns:
    """A design table with the DEM results joined, and the batch bookkeeping."""

    table: pd.DataFrame
    reused: int = 0
    ran: int = 0
    failed: int = 0
    wall_time_s: float = 0.0


@dataclass
class CampaignResult:
    """Everything the report needs (tables in actual units)."""

    config: CampaignConfig
    out_dir: Path
    target: dict
    factors: list                       # demcal.doe.Factor, all of them
    screening: StageRuns | None = None
    screening_result: object | None = None       # ScreeningResult
    rsm_factors: list[str] = field(default_factory=list)
    rsm: StageRuns | None = None
    rsm_result: object | None = None             # ResponseSurfaceResult
    optimization: object | None = None           # OptimizationResult
    verification: pd.DataFrame | None = None     # one row per verification run
    verification_runs: StageRuns | None = None
    solutions: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    runs: dict = field(default_factory=dict)
    calibration: dict = field(default_factory=dict)
    targets: list[dict] = field(default_factory=list)   # every target (the first is ``target``)
    response: str = "angle_deg"                         # the study's response (scene's name)
    refused: list[dict] = field(default_factory=list)   # runs without a response, and why
    bayes: object | None = None                         # demcal.calibrate.bayes.BayesOutcome


@dataclass
class Context:
    """What every stage needs: the config, the scene, the store and where runs go."""

    cfg: CampaignConfig
    here: Path
    out: Path
    store: RunStore
    executor: Executor
    progress: bool
    code_version: str

    @property
    def scene(self):
        from demcal.scenes.base import get_scene

        return get_scene(self.cfg.scene)

    @property
    def settings(self):
        return scene_settings(self.cfg)


# ------------------------------------------------------------------------- target

def measured_target(cfg: CampaignConfig, here: Path, target: Target | None = None) -> dict:
    """A target AoR (default: the campaign's only one): given, the mean of replicate photos,
    or a moisture prediction. A target outside (0, 90)° is an :class:`InputError`, so a
    moisture given in the wrong unit stops the campaign before any run."""
    t = target if target is not None else cfg.all_targets[0]
    d = _measure_target(t, here)
    a = d["angle_deg"]
    if not (isinstance(a, (int, float)) and math.isfinite(a) and 0 < a < 90):
        what = (f"the AoR predicted at moisture {t.moisture.moisture:g}" if t.moisture is not None
                else "the measured AoR")
        hint = (" (is the moisture in the data's unit: fraction or percent?)" if t.moisture is not None else "")
        raise InputError(f"target: {what} is {a:.4g}°, not an angle of repose in (0, 90)°{hint}")
    return d


def measure_targets(cfg: CampaignConfig, here: Path) -> list[dict]:
    """Every target, measured, with its name, response, tolerance and condition."""
    out = []
    for label, t in zip(target_labels(cfg), cfg.all_targets):
        d = measured_target(cfg, here, t)
        d.update(name=label, response=target_response(cfg, t),
                 tolerance_deg=t.tolerance_deg if t.tolerance_deg is not None else cfg.bayes.tolerance_deg,
                 set=list(t.set))
        out.append(d)
    return out


def _measure_target(t: Target, here: Path) -> dict:
    if t.angle_deg is not None:
        return {"source": "given", "angle_deg": float(t.angle_deg), "sd_deg": None}
    if t.photos is not None:
        from demcal.aor.measure import measure_photos

        paths = [resolve_path(here, p) for p in t.photos.paths]
        summary, _, _ = measure_photos(paths, base_diameter_mm=t.photos.base_diameter_mm,
                                       mm_per_px=t.photos.mm_per_px, per_flank=t.photos.per_flank)
        return {"source": "photos", "angle_deg": summary["mean_deg"], "sd_deg": summary["sd_deg"],
                "photos": [{"path": r["path"], "angle_deg": r["angle_deg"],
                            "r_squared": r["r_squared"]} for r in summary["photos"]]}
    from demcal.moisture import fit_moisture, predict_aor, read_moisture_table

    m = t.moisture
    cm, aor, _, _ = read_moisture_table(resolve_path(here, m.data))
    models = ("linear", "exponential") + (("exponential_offset",) if m.model == "exponential_offset" else ())
    an = fit_moisture(cm, aor, models=models, basis=m.basis)
    p = predict_aor(an, m.moisture, model=m.model)
    return {"source": "moisture", "angle_deg": float(p.aor_deg), "sd_deg": None,
            "moisture": m.moisture, "model": p.model, "level": p.level,
            "interval_deg": [float(p.lower_deg), float(p.upper_deg)], "basis": m.basis,
            "warnings": ([f"moisture {m.moisture:g} is outside the data's range: extrapolation"]
                         if p.extrapolated else [])}


# ------------------------------------------------------------------------- runs

def response_of(summary: dict | None, which: str) -> float:
    """The named response of a run's summary (degrees), NaN when missing."""
    if summary is None:
        return math.nan
    v = (summary.get("responses") or {}).get(which)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else math.nan


def _is_heap(summary: dict | None, min_fraction: float) -> bool:
    """Did enough spheres stay on the disc to call it a heap? (Scenes that report no sphere
    counts, e.g. a command's result.json, are taken at their word.)"""
    if summary is None:
        return False
    if "n_particles" not in summary or "n_heap" not in summary:
        return True
    n, n_heap = summary.get("n_particles") or 0, summary.get("n_heap") or 0
    return n > 0 and n_heap >= min_fraction * n


def why_missing(summary: dict | None, error: str | None, which: str, min_fraction: float) -> str | None:
    """Why a run has no ``which`` response (None when it has one)."""
    if summary is None:
        return f"run failed: {error or 'error'}"
    if not _is_heap(summary, min_fraction):
        return (f"no heap: {summary.get('n_heap')} of {summary.get('n_particles')} spheres stayed "
                f"on the disc (min_heap_fraction {min_fraction:g})")
    if math.isfinite(response_of(summary, which)):
        return None
    return (summary.get("refused") or {}).get(which) or f"no {which}"


def run_specs(ctx: Context, points: list[dict[str, float]], seeds: list[int], stage: str,
              sets: list[str] | tuple[str, ...] = ()) -> list[RunSpec]:
    """One run spec per point (factor values by *name*) and seed, under the condition ``sets``."""
    key_of = {f.name: f.key for f in ctx.cfg.factors}
    specs = []
    for values, seed in zip(points, seeds):
        config = ctx.scene.run_config(ctx.settings, ctx.here, {key_of[n]: float(v) for n, v in values.items()},
                                      int(seed), sets)
        specs.append(RunSpec(config=config, parameters={**values, "seed": int(seed)}, stage=stage,
                             scene=ctx.cfg.scene))
    return specs


def run_specs_batch(ctx: Context, specs: list[RunSpec], stage: str):
    return run_batch(specs, ctx.store, ctx.out / "runs", code_version=ctx.code_version,
                     progress=ctx.progress, description=stage, executor=ctx.executor)


def _run_table(ctx: Context, table: pd.DataFrame, names: list[str], held: dict[str, float],
               stage: str, sets: list[str] | tuple[str, ...] = ()) -> StageRuns:
    """Run every row of a design table (its factor columns and ``seed``) through the scene."""
    cfg = ctx.cfg
    points = [{**held, **{n: float(row[n]) for n in names}} for _, row in table.iterrows()]
    specs = run_specs(ctx, points, [int(s) for s in table["seed"]], stage, sets)
    outcome = run_specs_batch(ctx, specs, stage)
    response = target_response(cfg, cfg.all_targets[0])
    t = table.copy()
    t[RESPONSE] = [response_of(s, response) if _is_heap(s, cfg.min_heap_fraction) else math.nan
                   for s in outcome.results]
    for name in scene_responses(cfg):
        t[name] = [response_of(s, name) for s in outcome.results]
    if cfg.scene == "repose":
        t["r_squared"] = [_finite((s or {}).get("aor", {}).get("r_squared")) for s in outcome.results]
        t["stopped_because"] = [s.get("stopped_because") if s else "failed" for s in outcome.results]
        t["n_heap"] = [s.get("n_heap") if s else None for s in outcome.results]
        t["heap"] = [_is_heap(s, cfg.min_heap_fraction) for s in outcome.results]
    t["no_response_because"] = [why_missing(s, e, response, cfg.min_heap_fraction)
                                for s, e in zip(outcome.results, outcome.errors)]
    t["wall_time_s"] = outcome.timings
    t["run_key"] = [k[:16] for k in outcome.keys]
    t["error"] = outcome.errors
    return StageRuns(table=t, reused=outcome.reused, ran=outcome.ran, failed=outcome.failed,
                     wall_time_s=outcome.wall_time_s)


def _finite(v) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else math.nan


def refused_runs(stage: str, table: pd.DataFrame, names: list[str], out: Path) -> list[dict]:
    """The runs of a stage without a response: factors, the reason, the side-view image."""
    rows = []
    for _, r in table[table["no_response_because"].notna()].iterrows():
        img = out / "runs" / str(r["run_key"]) / "heap_side.png"
        rows.append({"stage": stage, "run_key": r["run_key"], "seed": int(r["seed"]),
                     **{n: float(r[n]) for n in names if n in r},
                     "reason": r["no_response_because"],
                     "image": str(img.relative_to(out)) if img.is_file() else None})
    return rows


def _usable(stage: StageRuns, what: str, notes: list[str], response: str = RESPONSE) -> pd.DataFrame:
    ok = stage.table[np.isfinite(stage.table[RESPONSE].to_numpy(dtype=float))]
    lost = len(stage.table) - len(ok)
    if lost:
        notes.append(f"{what}: {lost} of {len(stage.table)} runs gave no {response} (no heap on "
                     "the disc, a refused fit, or a failed run; listed in the report with the "
                     "reason) and were left out of the analysis")
    return ok


def _factor_objects(cfg: CampaignConfig):
    from demcal.doe import Factor

    return [Factor(name=f.name, low=f.low, high=f.high, unit=f.unit, center=f.center, key=f.key)
            for f in cfg.factors]


def _centre(f) -> float:
    return f.center if f.center is not None else 0.5 * (f.low + f.high)


def choose_rsm_factors(cfg: CampaignConfig, scr) -> tuple[list[str], list[str]]:
    """Box-Behnken factors: the configured list, else the significant ones (by |t|), capped
    at ``max_factors`` and filled up to ``min_factors`` with the next in the ranking."""
    rs = cfg.response_surface
    if rs.factors is not None:
        return list(rs.factors), []
    notes = []
    chosen = list(scr.significant[: rs.max_factors])
    if len(scr.significant) > rs.max_factors:
        notes.append(f"{len(scr.significant)} significant factors; the Box-Behnken design takes the "
                     f"{rs.max_factors} with the largest |t|: {', '.join(chosen)}")
    if len(chosen) < rs.min_factors:
        extra = [n for n in scr.ranking if n not in chosen][: rs.min_factors - len(chosen)]
        notes.append(f"{len(chosen)} significant factor(s) at α = {cfg.alpha:g}; filled up to "
                     f"{rs.min_factors} with the next by |t|: {', '.join(extra)}")
        chosen += extra
    return chosen, notes


# ------------------------------------------------------------------------- pipeline

def run_campaign(path: str | Path, out_dir: str | Path, *, scheduler: str | None = None,
                 progress: bool = True, write_report: bool = True,
                 connect_timeout: float = 10.0,
                 on_checked: Callable[[CampaignConfig, Path], None] | None = None) -> CampaignResult:
    """Run (or resume) the campaign of ``path`` in ``out_dir``; returns its results.

    ``out_dir/runs.sqlite`` is the run store, ``out_dir/runs/<key>/`` each run's files;
    the report (``report.html``, PNGs, CSVs, ``calibration.json``) is written at the end.
    Everything that can be checked is checked before the folder is created: the file, the
    targets (photos, moisture), the scheduler; then the folder is locked for this process
    (:class:`~demcal.calibrate.lock.OutDirLock`). ``on_checked(cfg, here)`` is called once
    all of that passed, before the first run (the CLI prints the Bond-number range there, so
    a bad file still gets exactly one line).
    """
    cfg, here = load_campaign(path)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    for parent in out.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"--out {out}: {parent} is a file, not a folder")
            break
    targets = measure_targets(cfg, here)
    code_version = store_code_version()
    with open_executor(workers=cfg.workers, scheduler=scheduler, connect_timeout=connect_timeout) as ex, \
            OutDirLock(out):
        if on_checked is not None:
            on_checked(cfg, here)
        if Path(path).resolve() != (out / "campaign.toml").resolve():
            shutil.copyfile(path, out / "campaign.toml")   # what this folder was run from
        res = CampaignResult(config=cfg, out_dir=out, target=targets[0], factors=_factor_objects(cfg),
                             targets=targets, response=targets[0]["response"])
        for t in targets:
            res.notes += t.get("warnings", [])
        with RunStore(out / "runs.sqlite") as store:
            ctx = Context(cfg, here, out, store, ex, progress, code_version)
            if cfg.strategy == "bayes":
                from demcal.calibrate.bayes import run_bayes

                res.bayes = run_bayes(ctx, res)
            else:
                _run_study(ctx, res)
            stages = [s for s in (res.screening, res.rsm, res.verification_runs) if s]
            if res.bayes is not None:
                res.runs = dict(res.bayes.bookkeeping)
            else:
                res.runs = {"reused": sum(s.reused for s in stages), "ran": sum(s.ran for s in stages),
                            "failed": sum(s.failed for s in stages),
                            "wall_time_s": sum(s.wall_time_s for s in stages)}
            res.runs["in_store"] = store.count("done")
        from demcal.jsonio import write_json

        res.calibration = calibration_record(res, code_version)
        write_json(out / "calibration.json", res.calibration)
        if write_report:
            from demcal.calibrate.report import write_report as _write

            _write(res)
    return res


def _run_study(ctx: Context, res: CampaignResult) -> None:
    """The study's pipeline: screening → Box-Behnken → optimizer → verification."""
    from demcal.doe import analyze_screening, box_behnken, fit_response_surface, optimize, plackett_burman

    cfg = ctx.cfg
    factors = res.factors
    by_name = {f.name: f for f in factors}
    centres = {f.name: _centre(f) for f in factors}
    target = res.target
    sets = target.get("set", [])
    response = res.response
    names: list[str] = []
    # -------------------------------------------------------- screening
    if "screening" in cfg.stages:
        sc = cfg.screening
        pb = plackett_burman(factors, sc.runs, center_points=sc.center_points, seed=sc.seed)
        res.screening = _run_table(ctx, pb, [f.name for f in factors], {}, "screening", sets)
        res.refused += refused_runs("screening", res.screening.table, [f.name for f in factors], ctx.out)
        ok = _usable(res.screening, "screening", res.notes, response)
        if len(ok) < len(factors) + 2:
            raise InputError(f"screening: only {len(ok)} of {len(pb)} runs gave {response}; too few "
                             f"for {len(factors)} factors (widen the base config or narrow the ranges)")
        res.screening_result = analyze_screening(ok, RESPONSE, factors, alpha=cfg.alpha)
        res.notes += list(res.screening_result.notes)

    # -------------------------------------------------------- response surface
    if "response_surface" in cfg.stages:
        names, notes = choose_rsm_factors(cfg, res.screening_result)
        res.notes += notes
        res.rsm_factors = names
        sel = [by_name[n] for n in names]
        held = {n: v for n, v in centres.items() if n not in names}
        rs = cfg.response_surface
        bbd = box_behnken(sel, rs.center_points, seed=rs.seed)
        res.rsm = _run_table(ctx, bbd, names, held, "response_surface", sets)
        res.refused += refused_runs("response_surface", res.rsm.table, names, ctx.out)
        ok = _usable(res.rsm, "response surface", res.notes, response)
        res.rsm_result = fit_response_surface(ok, RESPONSE, sel, reduce=rs.reduce)
        res.notes += list(res.rsm_result.notes)
        res.optimization = optimize(res.rsm_result.model, target["angle_deg"],
                                    n_solutions=max(cfg.verification.solutions, 1), seed=0)
        res.notes += list(res.optimization.warnings) + list(res.optimization.notes)

    # -------------------------------------------------------- verification
    if "verification" in cfg.stages and res.optimization is not None:
        vs = cfg.verification
        sols = res.optimization.solutions[: vs.solutions]
        rng = np.random.default_rng(vs.seed)
        rows = []
        for i, s in enumerate(sols, start=1):
            for rep in range(1, vs.replicates + 1):
                rows.append({"solution": i, "replicate": rep,
                             "seed": int(rng.integers(1, 2**31 - 1)),
                             **{n: float(s.factors[n]) for n in names},
                             "predicted_deg": float(s.predicted[RESPONSE])})
        vt = pd.DataFrame(rows)
        held = {n: v for n, v in centres.items() if n not in names}
        ver = _run_table(ctx, vt, names, held, "verification", sets)
        res.verification = ver.table
        res.refused += refused_runs("verification", ver.table, names, ctx.out)
        for i, s in enumerate(sols, start=1):
            got = ver.table[ver.table["solution"] == i][RESPONSE].to_numpy(dtype=float)
            got = got[np.isfinite(got)]
            mean = float(got.mean()) if got.size else None
            res.solutions.append({
                "rank": i,
                "factors": {**held, **{n: float(s.factors[n]) for n in names}},
                "varied": list(names),
                "predicted_deg": float(s.predicted[RESPONSE]),
                "desirability": float(s.desirability),
                "verified_deg": mean,
                "verified_sd_deg": float(got.std(ddof=1)) if got.size > 1 else None,
                "verified_runs": [float(v) for v in got],
                "error_deg": (mean - target["angle_deg"]) if mean is not None else None,
            })
        res.verification_runs = ver
    elif res.optimization is not None:
        held = {n: v for n, v in centres.items() if n not in res.rsm_factors}
        for i, s in enumerate(res.optimization.solutions[: cfg.verification.solutions], start=1):
            res.solutions.append({"rank": i, "factors": {**held, **s.factors},
                                  "varied": list(res.rsm_factors),
                                  "predicted_deg": float(s.predicted[RESPONSE]),
                                  "desirability": float(s.desirability), "verified_deg": None,
                                  "verified_sd_deg": None, "verified_runs": [], "error_deg": None})



def calibration_record(res: CampaignResult, code_version: str) -> dict:
    """``calibration.json``: the final parameter sets with predicted and verified AoR.

    ``bookkeeping`` (run counts, wall time) is the only part that differs between a
    resumed and an uninterrupted campaign.
    """
    cfg = res.config
    d: dict = {
        "kind": "demcal.calibration",
        "name": cfg.name,
        "scene": cfg.scene,
        "strategy": cfg.strategy,
        "code_version": code_version,
        "response": res.response,
        "target": res.target,
        "targets": res.targets,
        "factors": [f.to_dict() for f in res.factors],
        "solutions": res.solutions,
        "refused_runs": res.refused,
        "notes": res.notes,
    }
    if res.bayes is not None:
        from demcal.calibrate.bayes import bayes_record

        d.update(bayes_record(res.bayes))
        d["notes"] = res.notes
        d["bookkeeping"] = res.runs
        return d
    stages = [s for s in (res.screening, res.rsm, res.verification_runs) if s]
    d["runs_used"] = sum(len(s.table) for s in stages)
    # the study's "posterior": the optimizer's distinct solutions on the fitted surface
    d["posterior"] = [s["factors"] for s in res.solutions]
    if res.screening_result is not None:
        s = res.screening_result
        d["screening"] = {"runs": len(res.screening.table), "method": s.method, "alpha": s.alpha,
                          "significant": s.significant, "ranking": s.ranking,
                          "effects": s.effects, "p_values": s.p_values}
    if res.rsm_result is not None:
        r = res.rsm_result
        d["response_surface"] = {"factors": res.rsm_factors, "runs": len(res.rsm.table),
                                 "r_squared": r.r_squared, "adj_r_squared": r.adj_r_squared,
                                 "pred_r_squared": r.pred_r_squared, "lack_of_fit_p": r.lack_of_fit_p,
                                 "lack_of_fit_note": r.lack_of_fit_note,
                                 "equation": r.model.equation(), "coefficients": r.model.coefficients}
    if res.solutions and res.solutions[0]["verified_deg"] is not None:
        best = min((s for s in res.solutions if s["verified_deg"] is not None),
                   key=lambda s: abs(s["error_deg"]))
        d["best"] = {"rank": best["rank"], "factors": best["factors"],
                     "predicted_deg": best["predicted_deg"], "verified_deg": best["verified_deg"],
                     "error_deg": best["error_deg"],
                     "response": {res.response: best["verified_deg"]},
                     "error": {res.target["name"]: best["error_deg"]}}
    d["bookkeeping"] = res.runs
    return d
