"""The calibration pipeline (docs/design.md §2): one campaign file → calibrated parameters.

target AoR (given | photos | moisture) → Plackett-Burman screening → DEM runs → screening
analysis → Box-Behnken on the significant factors → DEM runs → quadratic response surface
→ desirability optimizer → verification DEM runs of the top solutions → report.

Resumable by construction: every design is a deterministic function of the campaign file
(design seeds are fixed), every DEM run is looked up in the run store before it is started,
and the analysis is recomputed from the stored results. Calling :func:`run_campaign` again
on the same folder reuses every finished run and runs only what is missing.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from demcal.calibrate.runner import RunSpec, run_batch
from demcal.calibrate.store import RunStore, _clean_json
from demcal.calibrate.store import code_version as store_code_version
from demcal.config.campaign import CampaignConfig, load_campaign, repose_for, resolve_path
from demcal.errors import InputError

RESPONSE = "aor_deg"   # the response column of every design table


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


# ------------------------------------------------------------------------- target

def measured_target(cfg: CampaignConfig, here: Path) -> dict:
    """The target AoR: given, the mean of replicate photos, or a moisture prediction."""
    t = cfg.target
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

def _response_of(summary: dict | None, which: str) -> float:
    if summary is None:
        return math.nan
    v = summary.get("aor", {}).get("angle_deg") if which == "angle_deg" else summary.get(which)
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else math.nan


def _is_heap(summary: dict | None, min_fraction: float) -> bool:
    """Did enough spheres stay on the disc to call it a heap?"""
    if summary is None:
        return False
    n, n_heap = summary.get("n_particles") or 0, summary.get("n_heap") or 0
    return n > 0 and n_heap >= min_fraction * n


def _run_table(cfg: CampaignConfig, here: Path, table: pd.DataFrame, names: list[str],
               held: dict[str, float], stage: str, store: RunStore, out: Path, *,
               scheduler: str | None, progress: bool, code_version: str) -> StageRuns:
    """Run every row of a design table (its factor columns and ``seed``) through the scene."""
    specs = []
    for _, row in table.iterrows():
        values = {**held, **{n: float(row[n]) for n in names}}
        seed = int(row["seed"])
        rc = repose_for(cfg, here, values, seed)
        specs.append(RunSpec(config=rc.model_dump(mode="json"), parameters={**values, "seed": seed},
                             stage=stage))
    outcome = run_batch(specs, store, out / "runs", code_version=code_version, workers=cfg.workers,
                        scheduler=scheduler, progress=progress, description=stage)
    t = table.copy()
    t[RESPONSE] = [_response_of(s, cfg.response) if _is_heap(s, cfg.min_heap_fraction) else math.nan
                   for s in outcome.results]
    t["gaussian_aor_deg"] = [_response_of(s, "angle_deg") for s in outcome.results]
    t["r_squared"] = [_response_of(s, "r_squared") for s in outcome.results]
    t["height_diameter_deg"] = [_response_of(s, "height_diameter_deg") for s in outcome.results]
    t["stopped_because"] = [s.get("stopped_because") if s else "failed" for s in outcome.results]
    t["n_heap"] = [s.get("n_heap") if s else None for s in outcome.results]
    t["heap"] = [_is_heap(s, cfg.min_heap_fraction) for s in outcome.results]
    t["wall_time_s"] = outcome.timings
    t["run_key"] = [k[:16] for k in outcome.keys]
    t["error"] = outcome.errors
    return StageRuns(table=t, reused=outcome.reused, ran=outcome.ran, failed=outcome.failed,
                     wall_time_s=outcome.wall_time_s)


def _usable(stage: StageRuns, what: str, notes: list[str]) -> pd.DataFrame:
    ok = stage.table[np.isfinite(stage.table[RESPONSE].to_numpy(dtype=float))]
    lost = len(stage.table) - len(ok)
    if lost:
        notes.append(f"{what}: {lost} of {len(stage.table)} runs gave no {RESPONSE} (no heap on "
                     "the disc, no fit, or failed) and were left out of the analysis")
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
                 progress: bool = True, write_report: bool = True) -> CampaignResult:
    """Run (or resume) the campaign of ``path`` in ``out_dir``; returns its results.

    ``out_dir/runs.sqlite`` is the run store, ``out_dir/runs/<key>/`` each run's files;
    the report (``report.html``, PNGs, CSVs, ``calibration.json``) is written at the end.
    """
    from demcal.doe import analyze_screening, box_behnken, fit_response_surface, optimize, plackett_burman

    cfg, here = load_campaign(path)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    if Path(path).resolve() != (out / "campaign.toml").resolve():
        shutil.copyfile(path, out / "campaign.toml")   # what this folder was run from
    code_version = store_code_version()
    factors = _factor_objects(cfg)
    by_name = {f.name: f for f in factors}
    centres = {f.name: _centre(f) for f in factors}
    target = measured_target(cfg, here)
    res = CampaignResult(config=cfg, out_dir=out, target=target, factors=factors)
    if target.get("warnings"):
        res.notes += target["warnings"]
    common = dict(scheduler=scheduler, progress=progress, code_version=code_version)

    with RunStore(out / "runs.sqlite") as store:
        # -------------------------------------------------------- screening
        if "screening" in cfg.stages:
            sc = cfg.screening
            pb = plackett_burman(factors, sc.runs, center_points=sc.center_points, seed=sc.seed)
            res.screening = _run_table(cfg, here, pb, [f.name for f in factors], {}, "screening",
                                       store, out, **common)
            ok = _usable(res.screening, "screening", res.notes)
            if len(ok) < len(factors) + 2:
                raise InputError(f"screening: only {len(ok)} of {len(pb)} runs gave an AoR; too few "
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
            res.rsm = _run_table(cfg, here, bbd, names, held, "response_surface", store, out, **common)
            ok = _usable(res.rsm, "response surface", res.notes)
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
            ver = _run_table(cfg, here, vt, names, held, "verification", store, out, **common)
            res.verification = ver.table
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

        stages = [s for s in (res.screening, res.rsm, res.verification_runs) if s]
        res.runs = {"reused": sum(s.reused for s in stages), "ran": sum(s.ran for s in stages),
                    "failed": sum(s.failed for s in stages), "in_store": store.count("done"),
                    "wall_time_s": sum(s.wall_time_s for s in stages)}

    res.calibration = calibration_record(res, code_version)
    (out / "calibration.json").write_text(json.dumps(_clean_json(res.calibration), indent=2) + "\n")
    if write_report:
        from demcal.calibrate.report import write_report as _write

        _write(res)
    return res


def calibration_record(res: CampaignResult, code_version: str) -> dict:
    """``calibration.json``: the final parameter sets with predicted and verified AoR.

    ``bookkeeping`` (run counts, wall time) is the only part that differs between a
    resumed and an uninterrupted campaign.
    """
    cfg = res.config
    d: dict = {
        "kind": "demcal.calibration",
        "name": cfg.name,
        "code_version": code_version,
        "response": cfg.response,
        "target": res.target,
        "factors": [f.to_dict() for f in res.factors],
        "solutions": res.solutions,
        "notes": res.notes,
    }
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
                     "error_deg": best["error_deg"]}
    d["bookkeeping"] = res.runs
    return d
