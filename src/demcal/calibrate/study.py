"""The study's strategy (``strategy = "study"``, the default; docs/calibrate.md).

Target AoR → Plackett-Burman screening → runs → screening analysis → Box-Behnken on the
significant factors → runs → quadratic response surface → desirability optimizer →
verification runs of the top solutions.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from demcal.calibrate.context import RESPONSE, CampaignResult, Context
from demcal.calibrate.runs import centre, refused_runs, run_table, usable
from demcal.calibrate.verdict import next_step_for, noise_warning, pooled_noise, verify
from demcal.config.campaign import CampaignConfig
from demcal.errors import InputError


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


class StudyStrategy:
    """The study's pipeline as a :class:`~demcal.calibrate.strategy.Strategy`."""

    name = "study"

    def run(self, ctx: Context, res: CampaignResult) -> dict:
        try:
            run_study(ctx, res)
        finally:
            stages = study_stages(res)
            res.runs = {"reused": sum(s.reused for s in stages), "ran": sum(s.ran for s in stages),
                        "failed": sum(s.failed for s in stages),
                        "wall_time_s": sum(s.wall_time_s for s in stages)}
        return study_record(res)


STRATEGY = StudyStrategy()

N_REACH_LOG2 = 12          # Sobol points of the box for the model's reach and the shrunk box


def study_stages(res: CampaignResult) -> list:
    """Every batch of the study (screening, Box-Behnken, refinement designs, verifications)."""
    return [s for s in (res.screening, res.rsm) if s] + list(res.extra_stages)


def _tolerance(res: CampaignResult) -> float:
    return float(res.target["tolerance_deg"])


def study_noise(res: CampaignResult, data: pd.DataFrame | None, names: list[str]) -> dict:
    """The pooled sd of the study's replicates: the screening's centre points, and every group
    of runs at the same response-surface point (Box-Behnken centre points, verification
    replicates, refinement points), each run with its own seed."""
    groups = []
    if res.screening is not None:
        t = res.screening.table
        cols = [f.name for f in res.factors]
        for _, g in t.groupby([t[c].round(12) for c in cols]):
            if len(g) > 1:
                groups.append(list(g[RESPONSE].astype(float)))
    if data is not None and len(data):
        for _, g in data.groupby([data[c].round(12) for c in names]):
            if len(g) > 1:
                groups.append(list(g[RESPONSE].astype(float)))
    return pooled_noise(groups, "centre points and verification replicates (their own seeds)")


def _held(res: CampaignResult, names: list[str]) -> dict[str, float]:
    return {f.name: centre(f) for f in res.factors if f.name not in names}


def model_reach(model, factors, seed: int = 0) -> tuple[float, float]:
    """(lowest, highest) prediction of ``model`` over the box of ``factors`` (a Sobol sample)."""
    X = _sobol_box(factors, seed)
    p = np.asarray(model.predict(X), dtype=float)
    return float(np.min(p)), float(np.max(p))


def _sobol_box(factors, seed: int, lows=None, highs=None) -> pd.DataFrame:
    from scipy.stats import qmc

    lo = np.array([f.low for f in factors] if lows is None else lows, dtype=float)
    hi = np.array([f.high for f in factors] if highs is None else highs, dtype=float)
    try:
        u = qmc.Sobol(d=len(factors), rng=np.random.default_rng(seed)).random(2**N_REACH_LOG2)
    except TypeError:   # pragma: no cover - SciPy < 1.15
        u = qmc.Sobol(d=len(factors), seed=np.random.default_rng(seed)).random(2**N_REACH_LOG2)
    return pd.DataFrame(lo + u * (hi - lo), columns=[f.name for f in factors])


def shrunk_box(model, factors, best: dict[str, float], target: float, tolerance: float,
               round_: int) -> tuple[np.ndarray, np.ndarray]:
    """The refinement box of round ``round_`` (1, 2, ...): centred on the best solution with
    half-widths of range/2^(round+1) per factor, shrunk further to the bounding box of the
    points of it where the model predicts the target within the tolerance (when there are
    any); clipped to the factor box."""
    lo = np.array([f.low for f in factors], dtype=float)
    hi = np.array([f.high for f in factors], dtype=float)
    c = np.array([best[f.name] for f in factors], dtype=float)
    h = (hi - lo) / 2 ** (round_ + 1)
    blo, bhi = np.maximum(lo, c - h), np.minimum(hi, c + h)
    X = _sobol_box(factors, 100 + round_, blo, bhi)
    ok = np.abs(np.asarray(model.predict(X), dtype=float) - target) <= tolerance
    if ok.sum() >= 2:
        pts = X.to_numpy()[ok]
        pad = 0.1 * (bhi - blo)
        blo = np.maximum(blo, pts.min(axis=0) - pad)
        bhi = np.minimum(bhi, pts.max(axis=0) + pad)
    return blo, bhi


def local_design(factors, blo: np.ndarray, bhi: np.ndarray, seed: int) -> pd.DataFrame:
    """A space-filling set (Latin hypercube) of 2k + 2 points in the box, each its own seed."""
    from scipy.stats import qmc

    k = len(factors)
    try:
        u = qmc.LatinHypercube(d=k, rng=np.random.default_rng([seed, 7])).random(2 * k + 2)
    except TypeError:   # pragma: no cover - SciPy < 1.15
        u = qmc.LatinHypercube(d=k, seed=np.random.default_rng([seed, 7])).random(2 * k + 2)
    t = pd.DataFrame(blo + u * (bhi - blo), columns=[f.name for f in factors])
    rng = np.random.default_rng([seed, 8])
    t["seed"] = [int(rng.integers(1, 2**31 - 1)) for _ in range(len(t))]
    return t


def run_study(ctx: Context, res: CampaignResult) -> None:
    """The study's pipeline: screening → Box-Behnken → optimizer → verification, then
    refinement rounds until a solution is verified (``verification.refinements``)."""
    from demcal.doe import analyze_screening, box_behnken, fit_response_surface, optimize, plackett_burman

    cfg = ctx.cfg
    factors = res.factors
    by_name = {f.name: f for f in factors}
    target = res.target
    sets = target.get("set", [])
    response = res.response
    names: list[str] = []
    data = None
    # -------------------------------------------------------- screening
    if "screening" in cfg.stages:
        sc = cfg.screening
        pb = plackett_burman(factors, sc.runs, center_points=sc.center_points, seed=sc.seed)
        ctx.event("stage", stage="screening", round=0)
        res.screening = run_table(ctx, pb, [f.name for f in factors], {}, "screening", sets)
        res.refused += refused_runs("screening", res.screening.table, [f.name for f in factors], ctx.out)
        ok = usable(res.screening, "screening", res.notes, response)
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
        held = _held(res, names)
        rs = cfg.response_surface
        bbd = box_behnken(sel, rs.center_points, seed=rs.seed)
        ctx.event("stage", stage="response_surface", round=0)
        res.rsm = run_table(ctx, bbd, names, held, "response_surface", sets)
        res.refused += refused_runs("response_surface", res.rsm.table, names, ctx.out)
        ok = usable(res.rsm, "response surface", res.notes, response)
        data = ok[names + [RESPONSE]].copy()
        res.rsm_result = fit_response_surface(ok, RESPONSE, sel, reduce=rs.reduce)
        res.notes += list(res.rsm_result.notes)
        res.optimization = optimize(res.rsm_result.model, target["angle_deg"],
                                    n_solutions=max(cfg.verification.solutions, 1), seed=0)
        res.notes += list(res.optimization.warnings) + list(res.optimization.notes)
        res.noise = study_noise(res, data, names)
        if "verification" in cfg.stages:
            w = noise_warning(res.noise, cfg.verification.replicates, _tolerance(res))
            if w:
                res.warnings.append(w)
                ctx.event("warning", line=w)

    # -------------------------------------------------------- verification (+ refinement)
    if "verification" in cfg.stages and res.optimization is not None:
        _verify_and_refine(ctx, res, names, data)
    elif res.optimization is not None:
        held = _held(res, res.rsm_factors)
        for i, s in enumerate(res.optimization.solutions[: cfg.verification.solutions], start=1):
            res.solutions.append({"rank": i, "factors": {**held, **s.factors},
                                  "varied": list(res.rsm_factors),
                                  "predicted_deg": float(s.predicted[RESPONSE]),
                                  "desirability": float(s.desirability), "verified_deg": None,
                                  "verified_sd_deg": None, "verified_runs": [], "error_deg": None})
    res.verdict = study_verdict(res)


def _verify_and_refine(ctx: Context, res: CampaignResult, names: list[str], data: pd.DataFrame) -> None:
    from demcal.doe import fit_response_surface, optimize

    cfg = ctx.cfg
    vs = cfg.verification
    target = res.target
    tol = _tolerance(res)
    sets = target.get("set", [])
    sel = [next(f for f in res.factors if f.name == n) for n in names]
    held = _held(res, names)
    tables = []
    for round_ in range(vs.refinements + 1):
        design_runs = 0
        box = None
        if round_ > 0:
            prev = res.rounds[-1]
            reach = model_reach(res.rsm_result.model, sel)
            if not (reach[0] - tol <= target["angle_deg"] <= reach[1] + tol):
                res.notes.append(f"refinement stopped: the target {target['angle_deg']:.2f}° is outside "
                                 f"the model's reach in the box ({reach[0]:.2f}–{reach[1]:.2f}°)")
                break
            best = min(prev["solutions"], key=lambda s: (abs(s["verification"]["error_deg"])
                                                         if s["verification"]["error_deg"] is not None
                                                         else np.inf))
            blo, bhi = shrunk_box(res.rsm_result.model, sel, best["factors"], target["angle_deg"], tol, round_)
            box = {f.name: [float(a), float(b)] for f, a, b in zip(sel, blo, bhi)}
            loc = local_design(sel, blo, bhi, vs.seed + 1000 * round_)
            stage = f"refinement {round_}"
            ctx.event("stage", stage=stage, round=round_)
            lr = run_table(ctx, loc, names, held, stage, sets)
            res.extra_stages.append(lr)
            res.refused += refused_runs(stage, lr.table, names, ctx.out)
            lok = usable(lr, stage, res.notes, res.response)
            design_runs = len(lr.table)
            data = pd.concat([data, lok[names + [RESPONSE]]], ignore_index=True)
            res.rsm_result = fit_response_surface(data, RESPONSE, sel, reduce=cfg.response_surface.reduce)
            res.optimization = optimize(res.rsm_result.model, target["angle_deg"],
                                        n_solutions=max(vs.solutions, 1), seed=round_)
        model_runs = int(len(data))   # the runs the surface of this round was fitted on
        sols = res.optimization.solutions[: vs.solutions]
        rng = np.random.default_rng(vs.seed if round_ == 0 else [vs.seed, round_])
        rows = []
        for i, s in enumerate(sols, start=1):
            for rep in range(1, vs.replicates + 1):
                rows.append({"solution": i, "replicate": rep,
                             "seed": int(rng.integers(1, 2**31 - 1)),
                             **{n: float(s.factors[n]) for n in names},
                             "predicted_deg": float(s.predicted[RESPONSE])})
        vt = pd.DataFrame(rows)
        stage = "verification" if round_ == 0 else f"verification {round_}"
        ctx.event("stage", stage=stage, round=round_)
        ver = run_table(ctx, vt, names, held, stage, sets)
        ver.table.insert(0, "round", round_)
        res.extra_stages.append(ver)
        tables.append(ver.table)
        res.refused += refused_runs(stage, ver.table, names, ctx.out)
        vok = ver.table[np.isfinite(ver.table[RESPONSE].to_numpy(dtype=float))]
        data = pd.concat([data, vok[names + [RESPONSE]]], ignore_index=True)   # they join the data
        res.noise = study_noise(res, data, names)
        solutions = []
        for i, s in enumerate(sols, start=1):
            got = ver.table[ver.table["solution"] == i][RESPONSE].to_numpy(dtype=float)
            got = got[np.isfinite(got)]
            v = verify(got, target, tol, res.noise)
            mean = v["mean_deg"]
            solutions.append({
                "rank": i,
                "round": round_,
                "factors": {**held, **{n: float(s.factors[n]) for n in names}},
                "varied": list(names),
                "predicted_deg": float(s.predicted[RESPONSE]),
                "desirability": float(s.desirability),
                "verified_deg": mean,
                "verified_sd_deg": v["sd_deg"],
                "verified_runs": [float(x) for x in got],
                "error_deg": v["error_deg"],
                "ci_deg": v["ci_deg"],
                "half_width_deg": v["half_width_deg"],
                "verified": v["verified"],
                "verification": v,
            })
        r = res.rsm_result
        res.rounds.append({"round": round_, "kind": "initial" if round_ == 0 else "refinement",
                           "box": box, "design_runs": design_runs, "verification_runs": len(ver.table),
                           "model": {"runs": model_runs, "r_squared": r.r_squared, "s": r.s},
                           "noise": dict(res.noise),
                           "solutions": [{"rank": s["rank"], "factors": s["factors"],
                                          "predicted_deg": s["predicted_deg"], "verification": s["verification"]}
                                         for s in solutions],
                           "verified": any(s["verified"] for s in solutions)})
        res.solutions = solutions
        ctx.event("batch", stage=stage, round=round_, best=_best_of(solutions))
        if res.rounds[-1]["verified"]:
            break
    res.verification = pd.concat(tables, ignore_index=True) if tables else None
    res.verification_runs = res.extra_stages[-1] if res.extra_stages else None


def _best_of(solutions: list[dict]) -> dict | None:
    done = [s for s in solutions if s.get("verified_deg") is not None]
    if not done:
        return None
    b = min(done, key=lambda s: (not s["verified"], abs(s["error_deg"])))
    return {**b["factors"], "predicted": b["predicted_deg"]}


def study_verdict(res: CampaignResult) -> dict:
    """``verdict``, ``verdict_reason``, ``next_step`` of a study campaign."""
    cfg = res.config
    tol = _tolerance(res)
    if "verification" not in cfg.stages or not res.rounds:
        return {"verdict": "not_verified", "verdict_reason": "the campaign ran no verification stage",
                "next_step": "add the verification stage to verify the optimizer's solutions"}
    ok = [s for s in res.solutions if s.get("verified")]
    n = len(res.rounds)
    if ok:
        b = min(ok, key=lambda s: abs(s["error_deg"]))
        v = b["verification"]
        ci = v["ci_deg"]
        ci_txt = f", 95 % interval {ci[0]:.2f}–{ci[1]:.2f}°" if ci else ""
        return {"verdict": "verified",
                "verdict_reason": (f"solution {b['rank']} of round {b['round']}: mean of {v['n']} runs "
                                   f"{v['mean_deg']:.2f}° ({v['error_deg']:+.2f}° from the target "
                                   f"{res.target['angle_deg']:.2f}°, tolerance ±{tol:g}°){ci_txt}"),
                "next_step": "use the calibrated parameters" + (
                    "" if ci is None or ci[1] - ci[0] <= 2 * tol else
                    f" (the interval is wider than the tolerance: more replicates would make it sure)")}
    done = [s for s in res.solutions if s.get("verified_deg") is not None]
    best = min(done, key=lambda s: abs(s["error_deg"]))["verification"] if done else None
    sel = [f for f in res.factors if f.name in res.rsm_factors]
    reach = model_reach(res.rsm_result.model, sel) if res.rsm_result is not None and sel else None
    reason, step = next_step_for(best, res.target, tol, reach=reach,
                                 budget_note=f" after {n} round(s)")
    return {"verdict": "not_verified", "verdict_reason": reason, "next_step": step}


def study_record(res: CampaignResult) -> dict:
    """The study's part of ``calibration.json``."""
    d: dict = {}
    d["runs_used"] = sum(len(s.table) for s in study_stages(res))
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
    done = [s for s in res.solutions if s.get("verified_deg") is not None]
    if done:
        best = min(done, key=lambda s: (not s.get("verified", False), abs(s["error_deg"])))
        d["best"] = {"rank": best["rank"], "factors": best["factors"],
                     "predicted_deg": best["predicted_deg"], "verified_deg": best["verified_deg"],
                     "error_deg": best["error_deg"],
                     "response": {res.response: best["verified_deg"]},
                     "error": {res.target["name"]: best["error_deg"]},
                     "verified": bool(best.get("verified")), "round": best.get("round", 0),
                     "verification": best.get("verification")}
    return d
