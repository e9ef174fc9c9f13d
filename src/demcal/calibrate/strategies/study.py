"""The study's strategy (``strategy = "study"``, the default; docs/calibrate.md).

Target AoR → Plackett-Burman screening → runs → screening analysis → Box-Behnken on the
significant factors → runs → quadratic response surface → desirability optimizer →
verification runs of the top solutions.

Several targets (``[[targets]]``, possibly of several scenes): every design point is run
once per condition (scene, set); each target's response gets its own quadratic surface;
the screening's factors are the union of each response's significant ones (by |t|); the
optimizer maximises the composite desirability of all the targets (Derringer & Suich 1980,
J. Qual. Technol. 12:214, the geometric mean of the individual "target is best"
desirabilities, as Minitab's Response Optimizer does); a solution is verified when every
target's replicated mean is within its tolerance.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from demcal.calibrate.context import RESPONSE, CampaignResult, Context
from demcal.calibrate.runs import refused_runs, run_table, target_column, usable
from demcal.calibrate.verdict.verification import (next_step_for, plan_line, pooled_noise, replicate_plan,
                                                   undecided_words, verify)
from demcal.config.campaign import CampaignConfig, factor_centre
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
    """The study's pipeline as a :class:`~demcal.calibrate.strategies.registry.Strategy`."""

    name = "study"

    def run(self, ctx: Context, res: CampaignResult) -> dict:
        try:
            run_study(ctx, res)
            from demcal.calibrate.verdict.uncertainty import study_uncertainty

            study_uncertainty(res, seed=ctx.cfg.verification.seed)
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


def columns(res: CampaignResult) -> list[str]:
    """The design-table column of each target's response (``aor_deg`` for a single target)."""
    return [RESPONSE] if len(res.targets) <= 1 else [target_column(t) for t in res.targets]


def _targets(res: CampaignResult) -> list[dict]:
    return res.targets if res.targets else [res.target]


def study_noise(res: CampaignResult, data: pd.DataFrame | None, names: list[str], col: str = RESPONSE) -> dict:
    """The pooled sd of the study's replicates: the screening's centre points, and every group
    of runs at the same response-surface point (Box-Behnken centre points, verification
    replicates, refinement points), each run with its own seed (of the response ``col``)."""
    groups = []
    if res.screening is not None:
        t = res.screening.table
        cols = [f.name for f in res.factors]
        for _, g in t.groupby([t[c].round(12) for c in cols]):
            if len(g) > 1:
                groups.append(list(g[col].astype(float)))
    if data is not None and len(data):
        for _, g in data.groupby([data[c].round(12) for c in names]):
            if len(g) > 1:
                groups.append(list(g[col].astype(float)))
    return pooled_noise(groups, "centre points and verification replicates (their own seeds)")


def _set_noise(res: CampaignResult, data: pd.DataFrame | None, names: list[str]) -> None:
    """``res.noise`` (the first target's) and ``res.noise_by_target`` (every target's)."""
    res.noise_by_target = {t["name"]: study_noise(res, data, names, c)
                           for t, c in zip(_targets(res), columns(res))}
    res.noise = res.noise_by_target[_targets(res)[0]["name"]]


def _finite_rows(df: pd.DataFrame, col: str) -> pd.DataFrame:
    return df[np.isfinite(df[col].to_numpy(dtype=float))]


def _fit_all(res: CampaignResult, data: pd.DataFrame, sel: list, reduce: bool) -> None:
    """One quadratic surface per target (``res.rsm_results``; ``res.rsm_result`` the first's)."""
    from demcal.doe import fit_response_surface

    res.rsm_results = {}
    res.rsm_fit_data = {}
    for t, c in zip(_targets(res), columns(res)):
        ok = _finite_rows(data, c)
        try:
            r = fit_response_surface(ok, c, sel, reduce=reduce)
        except InputError as e:
            raise InputError(_unfittable(t, data, ok, e, sel)) from None
        res.rsm_results[t["name"]] = r
        res.rsm_fit_data[t["name"]] = ok
        if len(res.rsm_results) > 1:
            res.notes += [f"{t['name']}: {n}" for n in r.notes]
    res.rsm_result = res.rsm_results[_targets(res)[0]["name"]]


def _unfittable(t: dict, data: pd.DataFrame, ok: pd.DataFrame, err: Exception, sel: list) -> str:
    """Why a target's surface cannot be fitted, and what to do: usually runs without the
    response (a Gaussian angle refused on towers or domes) left the design too thin."""
    gone = data[~data.index.isin(ok.index)]
    msg = f"target {t['name']} ({t['response']}): {err}"
    if not len(gone):
        return msg
    names = [n for n in (getattr(f, "name", f) for f in sel) if n in gone.columns]
    where = "; ".join(", ".join(f"{n} {row[n]:.4g}" for n in names) for _, row in gone.head(6).iterrows())
    return (f"{msg}. {len(gone)} of {len(data)} response-surface runs gave no {t['response']} "
            f"(at {where}{'; ...' if len(gone) > 6 else ''}), and the other {len(ok)} cannot estimate "
            "the quadratic model. Narrow the factor box away from those runs, or calibrate a "
            "response every heap shape has (response = \"height_diameter_deg\")")


def _optimize(res: CampaignResult, n_solutions: int, seed: int):
    """The desirability optimizer on the fitted surface(s): one target value, or the
    composite desirability of every target (Derringer–Suich)."""
    from demcal.doe import optimize
    from demcal.doe.optimize import Goal

    ts = _targets(res)
    if len(ts) == 1:
        return optimize(res.rsm_result.model, ts[0]["value"], n_solutions=n_solutions, seed=seed)
    models = [res.rsm_results[t["name"]].model for t in ts]
    goals = [Goal(response=c, goal="target", target=float(t["value"])) for t, c in zip(ts, columns(res))]
    return optimize(models, goals, n_solutions=n_solutions, seed=seed)


def _reach_all(res: CampaignResult, sel: list) -> dict[str, tuple[float, float]]:
    return {t["name"]: model_reach(res.rsm_results.get(t["name"], res.rsm_result).model, sel)
            for t in _targets(res)}


def _held(res: CampaignResult, names: list[str]) -> dict[str, float]:
    return {f.name: factor_centre(f) for f in res.factors if f.name not in names}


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


def shrunk_box(model, factors, best: dict[str, float], target, tolerance,
               round_: int) -> tuple[np.ndarray, np.ndarray]:
    """The refinement box of round ``round_`` (1, 2, ...): centred on the best solution with
    half-widths of range/2^(round+1) per factor, shrunk further to the bounding box of the
    points of it where the model predicts the target within the tolerance (when there are
    any); clipped to the factor box. ``model``, ``target`` and ``tolerance`` may be lists
    (several targets: every one within its tolerance)."""
    lo = np.array([f.low for f in factors], dtype=float)
    hi = np.array([f.high for f in factors], dtype=float)
    c = np.array([best[f.name] for f in factors], dtype=float)
    h = (hi - lo) / 2 ** (round_ + 1)
    blo, bhi = np.maximum(lo, c - h), np.minimum(hi, c + h)
    X = _sobol_box(factors, 100 + round_, blo, bhi)
    models = model if isinstance(model, (list, tuple)) else [model]
    tgts = target if isinstance(target, (list, tuple)) else [target]
    tols = tolerance if isinstance(tolerance, (list, tuple)) else [tolerance]
    ok = np.ones(len(X), dtype=bool)
    for m, tg, tl in zip(models, tgts, tols):
        ok &= np.abs(np.asarray(m.predict(X), dtype=float) - tg) <= tl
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


def _merged_screening(results: dict, alpha: float):
    """Several targets' screenings as one: significant = the union, ranked by each factor's
    largest |t| over the responses."""
    from types import SimpleNamespace

    names = list(next(iter(results.values())).ranking)
    best_t = {n: max(abs(r.t_values.get(n, 0.0)) for r in results.values()) for n in names}
    ranking = sorted(names, key=lambda n: -best_t[n])
    sig = [n for n in ranking if any(n in r.significant for r in results.values())]
    return SimpleNamespace(significant=sig, ranking=ranking)


def run_study(ctx: Context, res: CampaignResult) -> None:
    """The study's pipeline: screening → Box-Behnken → optimizer → verification, then
    refinement rounds until a solution is verified (``verification.refinements``)."""
    from demcal.doe import analyze_screening, box_behnken, plackett_burman

    cfg = ctx.cfg
    factors = res.factors
    by_name = {f.name: f for f in factors}
    targets = _targets(res)
    cols = columns(res)
    response = res.response
    names: list[str] = []
    data = None
    # -------------------------------------------------------- screening
    if "screening" in cfg.stages:
        sc = cfg.screening
        pb = plackett_burman(factors, sc.runs, center_points=sc.center_points, seed=sc.seed)
        ctx.event("stage", stage="screening", round=0)
        res.screening = run_table(ctx, pb, [f.name for f in factors], {}, "screening",
                                  targets[0].get("set", []), targets=targets)
        res.refused += refused_runs("screening", res.screening.table, [f.name for f in factors], ctx.out)
        ok = usable(res.screening, "screening", res.notes, response)
        results = {}
        for t, c in zip(targets, cols):
            okc = _finite_rows(res.screening.table, c)
            if len(okc) < len(factors) + 2:
                raise InputError(f"screening: only {len(okc)} of {len(pb)} runs gave {t['response']}"
                                 f"{'' if len(targets) == 1 else ' (' + t['name'] + ')'}; too few for "
                                 f"{len(factors)} factors (widen the base config or narrow the ranges)")
            results[t["name"]] = analyze_screening(okc if len(targets) > 1 else ok, c, factors, alpha=cfg.alpha)
        res.screening_result = results[targets[0]["name"]]
        res.screening_results = results
        res.notes += list(res.screening_result.notes)

    # -------------------------------------------------------- response surface
    if "response_surface" in cfg.stages:
        scr = (res.screening_result if len(targets) == 1 or res.screening_result is None
               else _merged_screening(res.screening_results, cfg.alpha))
        names, notes = choose_rsm_factors(cfg, scr)
        res.notes += notes
        res.rsm_factors = names
        sel = [by_name[n] for n in names]
        held = _held(res, names)
        rs = cfg.response_surface
        bbd = box_behnken(sel, rs.center_points, seed=rs.seed)
        ctx.event("stage", stage="response_surface", round=0)
        res.rsm = run_table(ctx, bbd, names, held, "response_surface", targets[0].get("set", []),
                            targets=targets)
        res.refused += refused_runs("response_surface", res.rsm.table, names, ctx.out)
        ok = usable(res.rsm, "response surface", res.notes, response)
        data = (ok if len(targets) == 1 else res.rsm.table)[names + cols].copy()
        if len(targets) == 1:
            from demcal.doe import fit_response_surface

            res.rsm_result = fit_response_surface(ok, RESPONSE, sel, reduce=rs.reduce)
            res.rsm_results = {targets[0]["name"]: res.rsm_result}
            res.rsm_fit_data = {targets[0]["name"]: ok}
        else:
            _fit_all(res, data, sel, rs.reduce)
        res.notes += list(res.rsm_result.notes)
        res.optimization = _optimize(res, max(cfg.verification.solutions, 1), 0)
        res.notes += list(res.optimization.warnings) + list(res.optimization.notes)
        _set_noise(res, data, names)
        if "verification" in cfg.stages:
            vs = cfg.verification
            cost = _run_cost(res.rsm.table)
            for t in targets:
                w, plan = replicate_plan(res.noise_by_target[t["name"]], t, t["tolerance"], vs.replicates,
                                         vs.most, cost)
                res.plans[t["name"]] = plan
                label = "" if len(targets) == 1 else f"{t['name']}: "
                if w:
                    res.warnings.append(label + w)
                    ctx.event("warning", line=label + w)
                elif (line := plan_line(plan, t)) is not None:
                    res.notes.append(label + line)
                    ctx.event("info", line=label + line)

    # -------------------------------------------------------- verification (+ refinement)
    if "verification" in cfg.stages and res.optimization is not None:
        _verify_and_refine(ctx, res, names, data)
    elif res.optimization is not None:
        held = _held(res, res.rsm_factors)
        for i, s in enumerate(res.optimization.solutions[: cfg.verification.solutions], start=1):
            res.solutions.append({"rank": i, "factors": {**held, **s.factors},
                                  "varied": list(res.rsm_factors),
                                  "predicted_deg": float(s.predicted[cols[0]]),
                                  "predicted": {t["name"]: float(s.predicted[c]) for t, c in zip(targets, cols)},
                                  "desirability": float(s.desirability), "verified_deg": None,
                                  "verified_sd_deg": None, "verified_runs": [], "error_deg": None})
    res.verdict = study_verdict(res)


def _verify_and_refine(ctx: Context, res: CampaignResult, names: list[str], data: pd.DataFrame) -> None:
    cfg = ctx.cfg
    vs = cfg.verification
    targets = _targets(res)
    cols = columns(res)
    first = targets[0]
    sets = first.get("set", [])
    sel = [next(f for f in res.factors if f.name == n) for n in names]
    held = _held(res, names)
    tables = []
    for round_ in range(vs.refinements + 1):
        design_runs = 0
        box = None
        if round_ > 0:
            prev = res.rounds[-1]
            reach = _reach_all(res, sel)
            out_of = [t for t in targets if not (reach[t["name"]][0] - t["tolerance"] <= t["value"]
                                                 <= reach[t["name"]][1] + t["tolerance"])]
            if out_of:
                t = out_of[0]
                lo, hi = reach[t["name"]]
                res.notes.append(f"refinement stopped: the target {_v(t)} "
                                 f"{'' if len(targets) == 1 else '(' + t['name'] + ') '}is outside "
                                 f"the model's reach in the box ({_v(t, lo, 2, False)}–{_v(t, hi)})")
                break
            best = min(prev["solutions"], key=_miss_key)
            models = [res.rsm_results[t["name"]].model for t in targets] if len(targets) > 1 else res.rsm_result.model
            tv = [t["value"] for t in targets] if len(targets) > 1 else first["value"]
            tl = [t["tolerance"] for t in targets] if len(targets) > 1 else first["tolerance"]
            blo, bhi = shrunk_box(models, sel, best["factors"], tv, tl, round_)
            box = {f.name: [float(a), float(b)] for f, a, b in zip(sel, blo, bhi)}
            loc = local_design(sel, blo, bhi, vs.seed + 1000 * round_)
            stage = f"refinement {round_}"
            ctx.event("stage", stage=stage, round=round_)
            lr = run_table(ctx, loc, names, held, stage, sets, targets=targets)
            res.extra_stages.append(lr)
            res.refused += refused_runs(stage, lr.table, names, ctx.out)
            lok = usable(lr, stage, res.notes, res.response)
            design_runs = len(lr.table)
            data = pd.concat([data, (lok if len(targets) == 1 else lr.table)[names + cols]], ignore_index=True)
            if len(targets) == 1:
                from demcal.doe import fit_response_surface

                res.rsm_result = fit_response_surface(data, RESPONSE, sel, reduce=cfg.response_surface.reduce)
                res.rsm_results = {first["name"]: res.rsm_result}
                res.rsm_fit_data = {first["name"]: data}
            else:
                _fit_all(res, data, sel, cfg.response_surface.reduce)
            res.optimization = _optimize(res, max(vs.solutions, 1), round_)
        model_runs = int(len(data))   # the runs the surface of this round was fitted on
        sols = res.optimization.solutions[: vs.solutions]
        rng = np.random.default_rng(vs.seed if round_ == 0 else [vs.seed, round_])
        rows = []
        for i, s in enumerate(sols, start=1):
            for rep in range(1, vs.replicates + 1):
                rows.append({"solution": i, "replicate": rep,
                             "seed": int(rng.integers(1, 2**31 - 1)),
                             **{n: float(s.factors[n]) for n in names},
                             "predicted_deg": float(s.predicted[cols[0]])})
        stage = "verification" if round_ == 0 else f"verification {round_}"
        base_data = data
        batches: list[pd.DataFrame] = []
        look = 1
        while True:
            # sequential replication (issue 35): a batch for every answer that wants one,
            # the decision checked after each (demcal.calibrate.verdict.equivalence)
            vt = pd.DataFrame(rows)
            st = stage if look == 1 else f"{stage} batch {look}"
            ctx.event("stage", stage=st, round=round_)
            ver = run_table(ctx, vt, names, held, st, sets, targets=targets)
            ver.table.insert(0, "round", round_)
            res.extra_stages.append(ver)
            tables.append(ver.table)
            batches.append(ver.table)
            res.refused += refused_runs(st, ver.table, names, ctx.out)
            vtab = pd.concat(batches, ignore_index=True)
            vok = vtab[np.isfinite(vtab[RESPONSE].to_numpy(dtype=float))] if len(targets) == 1 else vtab
            data = pd.concat([base_data, vok[names + cols]], ignore_index=True)   # they join the data
            _set_noise(res, data, names)
            cost = _run_cost(vtab)
            solutions = [_solution(res, i, s, round_, vtab, names, held, targets, cols, vs, cost)
                         for i, s in enumerate(sols, start=1)]
            if any(x["verified"] for x in solutions):
                break
            more = [x for x in solutions if x["wants_more"]]
            if not more:
                break
            look += 1
            rows = []
            for x in more:
                i = x["rank"]
                r2 = np.random.default_rng([vs.seed, round_, i, look])
                take = min(vs.replicates, vs.most - x["n_runs"])
                s = sols[i - 1]
                for rep in range(take):
                    rows.append({"solution": i, "replicate": x["n_runs"] + rep + 1,
                                 "seed": int(r2.integers(1, 2**31 - 1)),
                                 **{n: float(s.factors[n]) for n in names},
                                 "predicted_deg": float(s.predicted[cols[0]])})
        r = res.rsm_result
        spent = any(x["decision"] == "undecided" and x["promising"] and x["n_runs"] >= vs.most
                    for x in solutions)
        res.rounds.append({"round": round_, "kind": "initial" if round_ == 0 else "refinement",
                           "box": box, "design_runs": design_runs, "verification_runs": len(vtab),
                           "looks": look,
                           "model": {"runs": model_runs, "r_squared": r.r_squared, "s": r.s},
                           "noise": dict(res.noise),
                           "solutions": [{"rank": s["rank"], "factors": s["factors"],
                                          "predicted_deg": s["predicted_deg"], "verification": s["verification"],
                                          "decision": s["decision"],
                                          **({"verifications": s["verifications"], "predicted": s["predicted"]}
                                             if "verifications" in s else {})}
                                         for s in solutions],
                           "verified": any(s["verified"] for s in solutions),
                           "undecided": spent and not any(s["verified"] for s in solutions)})
        res.solutions = solutions
        ctx.event("batch", stage=stage, round=round_, best=_best_of(solutions))
        if res.rounds[-1]["verified"] or spent:
            break   # verified, or the replicate budget spent on a promising answer: refining cannot help
    res.verification = pd.concat(tables, ignore_index=True) if tables else None
    res.verification_runs = res.extra_stages[-1] if res.extra_stages else None


def _interval_words(v: dict, t: dict | None = None) -> str:
    """"90 % interval of the difference a to b (pooled noise sd s)" for a verdict line."""
    u = "°" if t is None or t.get("unit", "°") == "°" else f" {t['unit']}"
    iv = v.get("interval_deg")
    if not iv:
        return "no interval"
    return (f"90 % interval of the difference {iv[0]:+.2f} to {iv[1]:+.2f}{u} inside ±{v['tolerance_deg']:g}{u} "
            f"({v.get('noise_used')} noise sd {v['noise_sd']:.3g}{u})")


def _run_cost(table: pd.DataFrame) -> float | None:
    """The median CPU-s of a run (the runs' measured wall time, one thread each)."""
    w = pd.to_numeric(table.get("wall_time_s"), errors="coerce") if "wall_time_s" in table else None
    if w is None:
        return None
    w = w[np.isfinite(w)]
    return float(w.median()) if len(w) else None


def _solution(res: CampaignResult, i: int, s, round_: int, vtab: pd.DataFrame, names: list[str],
              held: dict, targets: list[dict], cols: list[str], vs, cost: float | None) -> dict:
    """One optimizer solution's verification so far: every target's record, and the
    solution's decision (verified: every target; different: any target; else undecided)."""
    per, runs_by = {}, {}
    mine = vtab[vtab["solution"] == i]
    for t, c in zip(targets, cols):
        got = mine[c].to_numpy(dtype=float)
        got = got[np.isfinite(got)]
        runs_by[t["name"]] = [float(x) for x in got]
        per[t["name"]] = verify(got, t, t["tolerance"], res.noise_by_target[t["name"]],
                                batch=vs.replicates, max_replicates=vs.most, run_cost_s=cost)
    first = targets[0]
    v = per[first["name"]]
    decisions = [x["decision"] for x in per.values()]
    decision = ("verified" if all(d == "verified" for d in decisions)
                else "different" if "different" in decisions else "undecided")
    promising = decision == "undecided" and all(x["decision"] == "verified" or x["promising"]
                                                for x in per.values())
    sol = {
        "rank": i,
        "round": round_,
        "factors": {**held, **{n: float(s.factors[n]) for n in names}},
        "varied": list(names),
        "predicted_deg": float(s.predicted[cols[0]]),
        "desirability": float(s.desirability),
        "verified_deg": v["mean_deg"],
        "verified_sd_deg": v["sd_deg"],
        "verified_runs": runs_by[first["name"]],
        "error_deg": v["error_deg"],
        "ci_deg": v["ci_deg"],
        "half_width_deg": v["half_width_deg"],
        "verified": decision == "verified",
        "decision": decision,
        "promising": promising,
        "n_runs": int(len(mine)),
        "wants_more": promising and len(mine) < vs.most,
        "verification": v,
    }
    if len(targets) > 1:
        sol["predicted"] = {t["name"]: float(s.predicted[c]) for t, c in zip(targets, cols)}
        sol["individual_desirability"] = {t["name"]: float(s.individual[c]) for t, c in zip(targets, cols)}
        sol["verifications"] = per
    return sol


def _v(t: dict, value: float | None = None, digits: int = 2, unit: bool = True) -> str:
    """A target's value (or ``value``) with its unit."""
    x = t["value"] if value is None else value
    u = t.get("unit", "°")
    return f"{x:.{digits}f}" + ((u if u == "°" else f" {u}") if unit and u else "")


def _miss(s: dict) -> float:
    """How far a verified solution is from the targets: the worst |error| / tolerance."""
    per = s.get("verifications") or ({"_": s["verification"]} if s.get("verification") else {})
    errs = [abs(v["error_deg"]) / v["tolerance_deg"] for v in per.values() if v.get("error_deg") is not None]
    return max(errs) if errs and len(errs) == len(per) else np.inf


def _miss_key(s: dict) -> float:
    v = s.get("verification") or {}
    if "verifications" not in s:
        return abs(v["error_deg"]) if v.get("error_deg") is not None else np.inf
    return _miss(s)


def _best_of(solutions: list[dict]) -> dict | None:
    done = [s for s in solutions if s.get("verified_deg") is not None]
    if not done:
        return None
    b = min(done, key=lambda s: (not s["verified"], _miss_key(s) if "verifications" in s else abs(s["error_deg"])))
    return {**b["factors"], "predicted": b["predicted_deg"]}


def study_verdict(res: CampaignResult) -> dict:
    """``verdict``, ``verdict_reason``, ``next_step`` of a study campaign."""
    cfg = res.config
    targets = _targets(res)
    if "verification" not in cfg.stages or not res.rounds:
        return {"verdict": "not_verified", "verdict_reason": "the campaign ran no verification stage",
                "next_step": "add the verification stage to verify the optimizer's solutions"}
    ok = [s for s in res.solutions if s.get("verified")]
    n = len(res.rounds)
    if ok and len(targets) == 1:
        tol = _tolerance(res)
        b = min(ok, key=lambda s: abs(s["error_deg"]))
        v = b["verification"]
        return {"verdict": "verified",
                "verdict_reason": (f"solution {b['rank']} of round {b['round']}: mean of {v['n']} runs "
                                   f"{v['mean_deg']:.2f}° ({v['error_deg']:+.2f}° from the target "
                                   f"{res.target['angle_deg']:.2f}°, tolerance ±{tol:g}°); "
                                   + _interval_words(v)),
                "next_step": "use the calibrated parameters"}
    if ok:
        b = min(ok, key=_miss)
        parts = [f"{t['name']}: mean of {b['verifications'][t['name']]['n']} runs "
                 f"{_v(t, b['verifications'][t['name']]['mean_deg'])} "
                 f"({b['verifications'][t['name']]['error_deg']:+.3g} from {_v(t)}, tolerance "
                 f"±{t['tolerance']:g}; {_interval_words(b['verifications'][t['name']], t)})" for t in targets]
        return {"verdict": "verified",
                "verdict_reason": f"solution {b['rank']} of round {b['round']}: " + "; ".join(parts),
                "next_step": "use the calibrated parameters"}
    spent = [s for s in res.solutions if s.get("decision") == "undecided" and s.get("promising")
             and not s.get("wants_more")]
    if spent:   # the replicate budget was spent on a promising answer before it was decided
        b = min(spent, key=_miss)
        per = b.get("verifications") or {targets[0]["name"]: b["verification"]}
        t = max((t for t in targets if per[t["name"]]["decision"] != "verified"),
                key=lambda t: per[t["name"]].get("runs_to_decide") or 10**9)
        label = "" if len(targets) == 1 else f"{t['name']}: "
        reason, step = undecided_words(per[t["name"]], t, t["tolerance"],
                                       f"solution {b['rank']} of round {b['round']}: {label}")
        return {"verdict": "undecided", "verdict_reason": reason, "next_step": step}
    done = [s for s in res.solutions if s.get("verified_deg") is not None]
    sel = [f for f in res.factors if f.name in res.rsm_factors]
    if len(targets) == 1:
        tol = _tolerance(res)
        best = min(done, key=lambda s: abs(s["error_deg"]))["verification"] if done else None
        reach = model_reach(res.rsm_result.model, sel) if res.rsm_result is not None and sel else None
        reason, step = next_step_for(best, res.target, tol, reach=reach,
                                     budget_note=f" after {n} round(s)")
        return {"verdict": "not_verified", "verdict_reason": reason, "next_step": step}
    reach = _reach_all(res, sel) if res.rsm_results and sel else {}
    for t in targets:
        if t["name"] in reach:
            lo, hi = reach[t["name"]]
            if not (lo - t["tolerance"] <= t["value"] <= hi + t["tolerance"]):
                return {"verdict": "not_verified",
                        "verdict_reason": (f"{t['name']}: the target {_v(t)} lies outside the range the "
                                           f"response surface reaches in the factor box "
                                           f"({_v(t, lo, 2, False)}–{_v(t, hi)})"),
                        "next_step": "widen the factor box: the target is out of reach of these ranges"}
    best = min(done, key=_miss) if done else None
    if best is None:
        reason, step = next_step_for(None, targets[0], targets[0]["tolerance"], reach=None)
        return {"verdict": "not_verified", "verdict_reason": reason, "next_step": step}
    worst = max(targets, key=lambda t: abs(best["verifications"][t["name"]]["error_deg"] or 0) / t["tolerance"])
    reason, step = next_step_for(best["verifications"][worst["name"]], worst, worst["tolerance"], reach=None,
                                 budget_note=f" after {n} round(s)")
    return {"verdict": "not_verified", "verdict_reason": f"{worst['name']}: {reason}", "next_step": step}


def study_record(res: CampaignResult) -> dict:
    """The study's part of ``calibration.json``."""
    d: dict = {}
    targets = _targets(res)
    d["runs_used"] = sum(len(s.table) for s in study_stages(res))
    # the study's "posterior": the optimizer's distinct solutions on the fitted surface
    d["posterior"] = [s["factors"] for s in res.solutions]
    if res.screening_result is not None:
        s = res.screening_result
        d["screening"] = {"runs": len(res.screening.table), "method": s.method, "alpha": s.alpha,
                          "significant": s.significant, "ranking": s.ranking,
                          "effects": s.effects, "p_values": s.p_values}
        if len(targets) > 1:
            d["screening"]["by_target"] = {n: {"significant": r.significant, "ranking": r.ranking,
                                               "effects": r.effects, "p_values": r.p_values}
                                           for n, r in getattr(res, "screening_results", {}).items()}
    if res.rsm_result is not None:
        def rsm_rec(r):
            return {"factors": res.rsm_factors, "runs": len(res.rsm.table),
                    "r_squared": r.r_squared, "adj_r_squared": r.adj_r_squared,
                    "pred_r_squared": r.pred_r_squared, "lack_of_fit_p": r.lack_of_fit_p,
                    "lack_of_fit_note": r.lack_of_fit_note, "s": r.s,
                    "equation": r.model.equation(), "coefficients": r.model.coefficients}
        d["response_surface"] = rsm_rec(res.rsm_result)
        if len(targets) > 1:
            d["response_surfaces"] = {n: rsm_rec(r) for n, r in res.rsm_results.items()}
            d["desirability"] = {"method": "Derringer-Suich composite desirability (geometric mean of "
                                           "each target's 'target is best' desirability, equal importance)",
                                 "goals": [{"target": t["name"], "response": t["response"], "value": t["value"],
                                            "lower": g.lower, "upper": g.upper}
                                           for t, g in zip(targets, res.optimization.goals)]}
    done = [s for s in res.solutions if s.get("verified_deg") is not None]
    if done:
        best = min(done, key=lambda s: (not s.get("verified", False),
                                        _miss(s) if "verifications" in s else abs(s["error_deg"])))
        if len(targets) == 1:
            response = {res.response: best["verified_deg"]}
            error = {res.target["name"]: best["error_deg"]}
        else:
            response = {t["name"]: best["verifications"][t["name"]]["mean_deg"] for t in targets}
            error = {t["name"]: best["verifications"][t["name"]]["error_deg"] for t in targets}
        d["best"] = {"rank": best["rank"], "factors": best["factors"],
                     "predicted_deg": best["predicted_deg"], "verified_deg": best["verified_deg"],
                     "error_deg": best["error_deg"],
                     "response": response,
                     "error": error,
                     "verified": bool(best.get("verified")), "round": best.get("round", 0),
                     "verification": best.get("verification")}
        if len(targets) > 1:
            d["best"]["predicted"] = best["predicted"]
            d["best"]["verifications"] = best["verifications"]
    return d
