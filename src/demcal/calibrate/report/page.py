"""The campaign report: ``report.html`` with PNG figures, CSVs of every table.

Files (in the campaign folder): ``report.html``; ``pareto.png``, ``main_effects.png``
(screening), ``contours.png``, ``residuals.png``, ``predicted_vs_measured.png`` (response
surface and verification); ``screening_design.csv``, ``screening_effects.csv``,
``rsm_design.csv``, ``rsm_coefficients.csv``, ``anova.csv``, ``solutions.csv``,
``verification.csv``, ``runs.csv`` (every run in the store). ``calibration.json`` is written
by the pipeline.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from demcal.calibrate.report.html import fmt as _fmt
from demcal.calibrate.report.html import table_html as _table_html
from demcal.calibrate.store.runstore import RunStore
from demcal.calibrate.verdict.uncertainty import per_target
from demcal.calibrate.verdict.verification import homogeneity_warning
from demcal.jsonio import write_json

RESPONSE = "aor_deg"


def predicted_vs_measured_plot(res, path: Path) -> Path:
    """DEM AoR of the Box-Behnken runs and of the verification runs against the model."""
    fig = Figure(figsize=(5.5, 5), layout="constrained")
    ax = fig.add_subplot()
    model = res.rsm_result.model
    t = res.rsm.table
    ok = t[np.isfinite(t[RESPONSE].to_numpy(dtype=float))]
    pred = model.predict(ok[res.rsm_factors])
    ax.plot(ok[RESPONSE], pred, "o", label="Box-Behnken runs")
    vals = list(ok[RESPONSE]) + list(pred)
    if res.verification is not None:
        v = res.verification
        vok = v[np.isfinite(v[RESPONSE].to_numpy(dtype=float))]
        ax.plot(vok[RESPONSE], vok["predicted_deg"], "s", color="tab:red", label="verification runs")
        vals += list(vok[RESPONSE]) + list(vok["predicted_deg"])
    tgt = res.target["angle_deg"]
    vals.append(tgt)
    lo, hi = min(vals) - 1, max(vals) + 1
    ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="y = x")
    ax.axvline(tgt, color="gray", ls=":", lw=1)
    ax.axhline(tgt, color="gray", ls=":", lw=1, label=f"target {tgt:.2f}°")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("DEM (measured on the simulated heap), °")
    ax.set_ylabel("response surface (predicted), °")
    ax.legend(fontsize=8)
    ax.set_title("Predicted vs measured AoR")
    fig.savefig(path, dpi=110)
    return path


def runs_table(store_path: Path) -> pd.DataFrame:
    """Every run in the store: key, stage, status, parameters, AoR, timings."""
    with RunStore(store_path) as store:
        recs = store.records()
    rows = []
    for r in recs:
        res = r.result or {}
        rows.append({"key": r.key[:16], "stage": r.stage, "status": r.status, **r.parameters,
                     **(res.get("responses") or {}),
                     "stopped_because": res.get("stopped_because"),
                     "wall_time_s": r.wall_time_s, "attempts": r.attempts, "error": r.error})
    return pd.DataFrame(rows)


def write_report(res) -> Path:
    """Write the CSVs, PNGs and ``report.html`` of a :class:`CampaignResult`; returns the HTML path."""
    from demcal.doe import write_csv
    from demcal.doe.plots import contour_plots, main_effects_plot, pareto_chart, residual_plots

    out: Path = res.out_dir
    cfg = res.config
    sections: list[str] = []
    figs: list[tuple[str, str]] = []

    cal = res.calibration or {}
    sections.append(verdict_banner(cal))
    t = res.target
    tgt = f"{t['angle_deg']:.2f}°" + (f" ± {t['sd_deg']:.2f}° (sd)" if t.get("sd_deg") else "")
    if t.get("unit", "°") != "°":
        tgt = f"{t['value']:.4g} {t['unit']}"
    src = {"given": "given in the campaign file", "photos": f"mean of {len(t.get('photos', []))} photos",
           "moisture": f"predicted at moisture {t.get('moisture')} ({t.get('model')} fit)"}[t["source"]]
    if len(res.targets) > 1:
        sections.append(f"<h2>Targets</h2><p>{len(res.targets)} targets, one parameter set; strategy "
                        f"<code>{html.escape(cfg.strategy)}</code>. Each design point is run once per "
                        "test (scene and condition); a solution is verified when every target is.</p>")
    else:
        sections.append(f"<h2>Target</h2><p>{'AoR ' if t.get('unit', '°') == '°' else ''}{tgt}, "
                        f"{html.escape(src)}. Response: "
                        f"<code>{html.escape(res.response)}</code> of the <code>{html.escape(cfg.scene)}</code> "
                        f"scene; strategy <code>{html.escape(cfg.strategy)}</code>.</p>")
    if t["source"] == "photos":
        sections.append(_table_html(pd.DataFrame(t["photos"])))
    if len(res.targets) > 1:
        sections.append(_table_html(pd.DataFrame([{k: x.get(k) for k in ("name", "scene", "response", "value",
                                                                         "tolerance", "unit", "source")}
                                                  | {"set": " ".join(x.get("set", []))}
                                                  for x in res.targets])))
    if res.bayes is not None:
        sections.append(bayes_section(res, figs))
    if getattr(res, "multifidelity", None) is not None:
        from demcal.calibrate.report.fidelity import fidelity_section

        sections.append(fidelity_section(res, figs))

    if res.screening is not None:
        write_csv(res.screening.table, out / "screening_design.csv")
        s = res.screening_result
        eff = pd.DataFrame({"factor": s.ranking, "effect": [s.effects[n] for n in s.ranking],
                            "t": [s.t_values[n] for n in s.ranking],
                            "p": [s.p_values[n] for n in s.ranking],
                            "contribution_percent": [s.contributions.get(n) for n in s.ranking],
                            "significant": [n in s.significant for n in s.ranking]})
        eff.to_csv(out / "screening_effects.csv", index=False)
        pareto_chart(s, out / "pareto.png")
        ok = res.screening.table[np.isfinite(res.screening.table[RESPONSE].to_numpy(dtype=float))]
        main_effects_plot(ok, RESPONSE, res.factors, out / "main_effects.png")
        figs += [("pareto.png", "Pareto chart (screening)"), ("main_effects.png", "Main effects")]
        sections.append(
            f"<h2>Screening (Plackett-Burman, {len(res.screening.table)} runs)</h2>"
            f"<p>Method {html.escape(s.method)}, α = {s.alpha:g}; significant: "
            f"<b>{html.escape(', '.join(s.significant) or 'none')}</b>.</p>"
            + _table_html(eff) + '<p><img src="pareto.png"> <img src="main_effects.png"></p>'
            + "<details><summary>design and results</summary>" + _table_html(res.screening.table) + "</details>")

    if res.rsm_result is not None:
        r = res.rsm_result
        write_csv(res.rsm.table, out / "rsm_design.csv")
        r.anova.to_csv(out / "anova.csv", index=False)
        coef = pd.DataFrame({"term": list(r.model.coefficients), "actual": list(r.model.coefficients.values()),
                             "coded": [r.model.coded_coefficients.get(k) for k in r.model.coefficients]})
        coef.to_csv(out / "rsm_coefficients.csv", index=False)
        r.model.save(out / "aor_model.json")
        ok = res.rsm.table[np.isfinite(res.rsm.table[RESPONSE].to_numpy(dtype=float))]
        contour_plots(r.model, out / "contours.png", points=ok)
        residual_plots(r, out / "residuals.png")
        predicted_vs_measured_plot(res, out / "predicted_vs_measured.png")
        figs += [("contours.png", "Response-surface contours"), ("residuals.png", "Residuals"),
                 ("predicted_vs_measured.png", "Predicted vs measured")]
        lof = (f"{r.lack_of_fit_p:.3g}" if r.lack_of_fit_p is not None else html.escape(r.lack_of_fit_note))
        sections.append(
            f"<h2>Response surface (Box-Behnken on {html.escape(', '.join(res.rsm_factors))}, "
            f"{len(res.rsm.table)} runs)</h2>"
            f"<p>R² = {_fmt(r.r_squared)}, adjusted R² = {_fmt(r.adj_r_squared)}, predicted R² = "
            f"{_fmt(r.pred_r_squared)}; lack of fit p: {lof}.</p>"
            f"<p><code>{html.escape(r.model.equation())}</code></p>"
            + _table_html(r.anova) + '<p><img src="contours.png"></p>'
            + '<p><img src="predicted_vs_measured.png"> <img src="residuals.png" width="520"></p>'
            + "<details><summary>design and results</summary>" + _table_html(res.rsm.table) + "</details>")

    if len(getattr(res, "rsm_results", {}) or {}) > 1:
        items = "".join(f"<li><b>{html.escape(n)}</b>: R² {_fmt(r.r_squared)}, s {_fmt(r.s)}; "
                        f"<code>{html.escape(r.model.equation())}</code></li>" for n, r in res.rsm_results.items())
        sections.append("<h3>One response surface per target</h3><p>The optimizer maximises their "
                        "composite desirability (Derringer–Suich: the geometric mean of each target's "
                        "'target is best' desirability, as Minitab's Response Optimizer).</p><ul>" + items + "</ul>")

    if res.solutions and cfg.strategy != "multifidelity":
        rows = []
        for s in res.solutions:
            rows.append({"rank": s["rank"], **{n: s["factors"][n] for n in s["varied"]},
                         "desirability": s["desirability"], "predicted_deg": s["predicted_deg"],
                         "verified_deg": s["verified_deg"], "verified_sd_deg": s["verified_sd_deg"],
                         "ci_low_deg": (s.get("ci_deg") or [None, None])[0],
                         "ci_high_deg": (s.get("ci_deg") or [None, None])[1],
                         "runs": len(s.get("verified_runs") or []),
                         "error_deg": s["error_deg"], "verified": s.get("verified")})
        for row, s in zip(rows, res.solutions):
            for name, v in (s.get("verifications") or {}).items():
                row[f"{name} predicted"] = (s.get("predicted") or {}).get(name)
                row[f"{name} verified"] = v.get("mean_deg")
                row[f"{name} ok"] = v.get("verified")
        sol = pd.DataFrame(rows)
        sol.to_csv(out / "solutions.csv", index=False)
        held = {k: v for k, v in res.solutions[0]["factors"].items() if k not in res.solutions[0]["varied"]}
        held_txt = (", ".join(f"{k} = {v:g}" for k, v in held.items()) or "none")
        sections.append("<h2>Calibrated parameter sets and verification</h2>"
                        f"<p>Target {t['angle_deg']:.2f}°. Factors not in the response surface are held at "
                        f"their centre: {html.escape(held_txt)}. One AoR cannot pin down several "
                        "parameters: the solutions below are distinct points of the set the model maps "
                        "to the target.</p>" + _table_html(sol))
        if res.verification is not None:
            write_csv(res.verification, out / "verification.csv")
            sections.append("<details><summary>verification runs</summary>"
                            + _table_html(res.verification) + "</details>")

    sections.append(noise_section(cal))
    # one record, or (multifidelity: one answer per target) one per target under by_target
    for name, rec in per_target(cal.get("identifiability")):
        png = f"identifiability_{_slug(name)}.png" if name else "identifiability.png"
        identifiability_plot(rec, out / png)
        figs.append((png, f"Identifiability ({name})" if name else "Identifiability"))
        sections.append(identifiability_section(rec, png, name))
    samples = res.interval_samples_by_target or {None: res.interval_samples}
    for name, rec in per_target(cal.get("intervals")):
        X = samples.get(name)
        if X is None or not len(X):
            continue
        png, csv = ((f"intervals_{_slug(name)}.png", f"interval_samples_{_slug(name)}.csv") if name
                    else ("intervals.png", "interval_samples.csv"))
        intervals_plot(res, rec, out / png, X)
        pd.DataFrame(X, columns=list(rec["factors"])).to_csv(out / csv, index=False)
        figs.append((png, f"Credible intervals ({name})" if name else "Credible intervals"))
        sections.append(intervals_section(rec, png, name))
    if res.rounds and cfg.strategy == "study":
        rounds_plot(res, out / "rounds.png")
        figs.append(("rounds.png", "Verification rounds"))
        sections.append(rounds_section(res))

    if res.refused:
        pd.DataFrame(res.refused).to_csv(out / "refused_runs.csv", index=False)
        items = []
        for r in res.refused:
            img = (f'<br><img src="{html.escape(r["image"])}" width="360">' if r.get("image") else "")
            vals = ", ".join(f"{n} = {r[n]:.4g}" for n in (f.name for f in res.factors) if n in r)
            items.append(f"<li><b>{html.escape(r['stage'])}</b>, run <code>{html.escape(str(r['run_key']))}</code> "
                         f"({html.escape(vals)}): {html.escape(str(r['reason']))}{img}</li>")
        sections.append(f"<h2>Runs without a response ({len(res.refused)})</h2><p>Left out of the "
                        "analysis, with the reason (a refused fit, no heap, a failed run) and the "
                        "side view of the heap where the run drew one; also in "
                        "<code>refused_runs.csv</code>.</p><ul>" + "".join(items) + "</ul>")

    runs = runs_table(out / "runs.sqlite")
    runs.to_csv(out / "runs.csv", index=False)
    b = res.runs
    sections.append(f"<h2>Runs</h2><p>{b.get('in_store', 0)} finished runs in the store "
                    f"(<code>runs.sqlite</code>); this call ran {b.get('ran', 0)}, reused {b.get('reused', 0)}, "
                    f"{b.get('failed', 0)} failed. All runs: <code>runs.csv</code>; each run's files: "
                    "<code>runs/&lt;key&gt;/</code>.</p>")
    if res.notes:
        sections.append("<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in res.notes)
                        + "</ul>")
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>demcal calibration: {html.escape(cfg.name)}</title>
<style>
body {{ font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }}
table {{ border-collapse: collapse; font-size: 12px; margin: 0.5em 0; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: right; }}
th {{ background: #f0f0f0; }}
img {{ max-width: 100%; vertical-align: top; }}
code {{ font-size: 12px; }}
.verdict {{ padding: 0.8em 1em; border-radius: 6px; font-size: 16px; margin: 1em 0; }}
.verdict.verified {{ background: #e3f5e1; border: 2px solid #2e7d32; }}
.verdict.not_verified {{ background: #fff4e0; border: 2px solid #ef6c00; }}
.verdict.undecided {{ background: #eef3fb; border: 2px solid #1565c0; }}
.verdict.failed {{ background: #fde7e7; border: 2px solid #c62828; }}
</style></head><body>
<h1>Calibration campaign: {html.escape(cfg.name)}</h1>
{''.join(sections)}
<p><small>calibration.json holds the final parameter sets; generated by demcal
{html.escape(str(res.calibration.get('code_version', '')))}.</small></p>
</body></html>
"""
    path = out / "report.html"
    tmp = path.with_name(".report.html.tmp")
    tmp.write_text(page)
    tmp.replace(path)
    write_json(out / "figures.json", [f for f, _ in figs], indent=None)
    return path


VERDICT_WORDS = {"verified": "Verified", "not_verified": "Not verified", "undecided": "Undecided",
                 "failed": "Failed"}


def verdict_banner(cal: dict) -> str:
    """The banner atop the report: the verdict, its reason and the next step."""
    v = cal.get("verdict")
    if v is None:
        return ""
    fail = cal.get("failure") or {}
    tail = (f"<pre>{html.escape(fail['stderr_tail'])}</pre>" if fail.get("stderr_tail") else "")
    return (f'<div class="verdict {html.escape(v)}"><b>{VERDICT_WORDS.get(v, html.escape(v))}</b>: '
            f"{html.escape(str(cal.get('verdict_reason') or ''))}<br>Next step: "
            f"{html.escape(str(cal.get('next_step') or ''))}{tail}</div>")


def noise_section(cal: dict) -> str:
    """The measured noise of the response (pooled sd of the replicates)."""
    n = cal.get("noise") or {}
    if not n:
        return ""
    by = cal.get("noise_by_target")
    if by:
        rows = [{"target": k, "sd": v.get("sd"), "dof": v.get("dof"), "groups": v.get("groups"),
                 "runs": v.get("runs")} for k, v in by.items()]
        warn = "".join(f"<li>{html.escape(w)}</li>" for w in cal.get("warnings") or [])
        return ("<h2>Noise of the responses</h2><p>Each target's pooled sd of replicate runs, in its "
                "response's unit (never pooled across responses).</p>" + _table_html(pd.DataFrame(rows))
                + (f"<ul>{warn}</ul>" if warn else ""))
    if n.get("sd") is None:
        body = "not measured: no replicated runs (add centre points or verification replicates)."
    else:
        body = (f"sd {n['sd']:.3g}° with {n['dof']} degrees of freedom, pooled over {n['groups']} "
                f"groups of replicate runs ({n['runs']} runs: {html.escape(n['source'])}). The response "
                "surface's pure error and every verification interval use it.")
        h = n.get("homogeneity") or {}
        if h.get("statistic") is not None:
            sds = ", ".join(f"{v:.3g}°" for v in h["group_sd"])
            body += (f" Each group's own sd: {sds}; Bartlett's test of one variance for all: "
                     f"χ² = {h['statistic']:.3g} ({h['dof']} dof), p = {h['p_value']:.2g}.")
            if (w := homogeneity_warning(n)) is not None:
                body += f" <b>{html.escape(w[0].upper() + w[1:])}.</b>"
    warn = "".join(f"<li>{html.escape(w)}</li>" for w in cal.get("warnings") or [])
    return f"<h2>Noise of the response</h2><p>{body}</p>" + (f"<ul>{warn}</ul>" if warn else "")


def _noise_used(v: dict) -> str:
    """Which noise an interval used: the answer's own replicates' sd, or the pooled one."""
    if v.get("noise_used") is None or v.get("noise_sd") is None:
        return ""
    return f"{v['noise_used']} sd {v['noise_sd']:.3g}"


def rounds_section(res) -> str:
    """One row per verification round of the study (initial, refinements)."""
    rows = []
    for r in res.rounds:
        for s in r["solutions"]:
            v = s["verification"]
            rows.append({"round": r["round"], "kind": r["kind"], "design_runs": r["design_runs"],
                         "model_runs": r["model"]["runs"], "R²": r["model"]["r_squared"],
                         "solution": s["rank"], "predicted_deg": s["predicted_deg"],
                         "mean_deg": v["mean_deg"], "ci_low_deg": (v["ci_deg"] or [None, None])[0],
                         "ci_high_deg": (v["ci_deg"] or [None, None])[1], "n": v["n"],
                         "decision": v.get("decision", "verified" if v["verified"] else "not verified"),
                         "noise": _noise_used(v),
                         "box": "; ".join(f"{k} {a:.4g}–{b:.4g}" for k, (a, b) in (r["box"] or {}).items())})
    return ("<h2>Rounds: verification and refinement</h2><p>Each round verifies the optimizer's "
            "solutions with replicated runs, in batches, until the 90 % interval of (mean − target) "
            "shows equivalence (inside ±tolerance) or a difference (wholly outside), or "
            "<code>max_replicates</code> runs are in (ci: that interval around the mean; noise: the "
            "answer's own sd when Bartlett's test rejects one noise over the box, else the pooled sd). "
            "When none is verified, the verification runs join the "
            "data, a local design is run in a box shrunk around the best solution, and the surface is "
            "refitted and re-optimized.</p>" + _table_html(pd.DataFrame(rows))
            + '<p><img src="rounds.png"></p>')


def rounds_plot(res, path: Path) -> Path:
    """Each round's verified means with their 90 % repeated intervals against the target band."""
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    tgt, tol = res.target["angle_deg"], res.target["tolerance_deg"]
    ax.axhspan(tgt - tol, tgt + tol, color="tab:green", alpha=0.15, label=f"target ± {tol:g}°")
    ax.axhline(tgt, color="tab:green", lw=1)
    for r in res.rounds:
        k = len(r["solutions"])
        for j, s in enumerate(r["solutions"]):
            v = s["verification"]
            if v["mean_deg"] is None:
                continue
            x = r["round"] + (j - (k - 1) / 2) * 0.08
            err = None
            if v["ci_deg"]:
                err = [[v["mean_deg"] - v["ci_deg"][0]], [v["ci_deg"][1] - v["mean_deg"]]]
            ax.errorbar([x], [v["mean_deg"]], yerr=err, fmt="o", capsize=4,
                        color="tab:green" if v["verified"] else "tab:red")
            ax.plot([x], [s["predicted_deg"]], "x", color="gray")
    ax.set_xticks([r["round"] for r in res.rounds])
    ax.set_xlabel("round (0: first verification; then refinements)")
    ax.set_ylabel("verified mean AoR, ° (90 % repeated CI); x: predicted")
    ax.legend(fontsize=8)
    ax.set_title("Calibration rounds")
    fig.savefig(path, dpi=110)
    return path


def posterior_plot(o, path: Path) -> Path:
    """1-D and 2-D marginals of the posterior set (corner plot), with the runs and the best point."""
    names = o.factor_names
    d = len(names)
    post = np.array([[s[n] for n in names] for s in o.posterior]) if o.posterior else np.empty((0, d))
    runs = np.array([[p.values[n] for n in names] for p in o.points])
    size = 2.3 * d + 0.8
    fig = Figure(figsize=(size, size), layout="constrained")
    best = o.best["factors"] if o.best else None
    for i in range(d):
        for j in range(d):
            if j > i:
                continue
            ax = fig.add_subplot(d, d, i * d + j + 1)
            if i == j:
                if len(post):
                    ax.hist(post[:, i], bins=20, range=(o.lows[i], o.highs[i]), color="tab:blue", alpha=0.7)
                if best:
                    ax.axvline(best[names[i]], color="tab:red", lw=1.5)
                ax.set_xlim(o.lows[i], o.highs[i])
                ax.set_yticks([])
            else:
                if len(post):
                    ax.plot(post[:, j], post[:, i], ".", ms=2, color="tab:blue", alpha=0.4,
                            label="posterior set")
                ax.plot(runs[:, j], runs[:, i], "k+", ms=6, label="runs")
                if best:
                    ax.plot(best[names[j]], best[names[i]], "*", color="tab:red", ms=12, label="best")
                ax.set_xlim(o.lows[j], o.highs[j])
                ax.set_ylim(o.lows[i], o.highs[i])
                if i == 1 and j == 0:
                    ax.legend(fontsize=7, loc="best")
            if i == d - 1:
                ax.set_xlabel(names[j])
            if j == 0 and i != j:
                ax.set_ylabel(names[i])
    fig.suptitle(f"Posterior set: {len(post)} samples consistent with the target(s)")
    fig.savefig(path, dpi=100)
    return path


def convergence_plot(o, path: Path) -> Path:
    """Each run's misfit D = max |response − target| / tolerance, in run order."""
    fig = Figure(figsize=(6, 3.5), layout="constrained")
    ax = fig.add_subplot()
    colors = {"initial": "tab:gray", "replicate": "tab:olive", "acquisition": "tab:blue",
              "verification": "tab:red"}
    for kind, c in colors.items():
        pts = [(p.index + 1, p.misfit(o.targets)) for p in o.points if p.kind == kind]
        if pts:
            ax.plot(*zip(*pts), "o", color=c, label=kind)
    ax.axhline(1.0, color="k", ls="--", lw=1, label="tolerance")
    ax.set_yscale("log")
    ax.set_xlabel("point (run order)")
    ax.set_ylabel("misfit |AoR − target| / tolerance")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return path


def bayes_section(res, figs: list) -> str:
    """The Bayesian strategy's part of the report (and its figures and CSV)."""
    o = res.bayes
    out = res.out_dir
    rows = []
    for p in o.points:
        rows.append({"point": p.index, "round": p.round, "kind": p.kind,
                     "verifies": p.verifies if p.verifies is not None else "", **p.values,
                     **{f"{t['name']} ({t['response']})": v for t, v in zip(o.targets, p.responses)},
                     "misfit": p.misfit(o.targets), "seed": p.seed})
    table = pd.DataFrame(rows)
    table.to_csv(out / "bayes_runs.csv", index=False)
    pd.DataFrame(o.posterior).to_csv(out / "posterior.csv", index=False)
    posterior_plot(o, out / "posterior.png")
    convergence_plot(o, out / "convergence.png")
    figs += [("posterior.png", "Posterior set"), ("convergence.png", "Misfit per run")]
    b = o.best
    if b:
        best = ("; ".join(f"{k} = {v:.4g}" for k, v in b["factors"].items()) + " → "
                + "; ".join(f"{k}: {b['response'][k]:.2f}{_unit(res, k)} (error {b['error'][k]:+.2f}{_unit(res, k)})"
                            for k in b["response"]))
    else:
        best = "none (no run gave a response)"
    return (f"<h2>Sequential Bayesian design ({o.runs_used} runs)</h2>"
            f"<p>Stopped: {html.escape(o.stop_reason)}. Best ({'verified' if o.verified else 'not verified'}): "
            f"{html.escape(best)}.</p>"
            f"<p>Surrogate(s): <code>{html.escape('; '.join(o.gp_kernels))}</code>.</p>"
            f"<p>The posterior set: {len(o.posterior)} factor combinations drawn from the box with "
            f"the surrogate's probability that their response is within tolerance of every target "
            f"({100 * o.posterior_fraction:.1f} % of the box accepted; <code>posterior.csv</code>). "
            "With one AoR and several factors it is a band, not a point: every combination in it "
            "reproduces the target as well as the runs can tell.</p>"
            '<p><img src="posterior.png"> <img src="convergence.png"></p>'
            + _bayes_verifications(res)
            + "<details><summary>all runs</summary>" + _table_html(table) + "</details>")


def _unit(res, name: str) -> str:
    """A target's unit as printed after a number (° or " kg/m³")."""
    t = next((x for x in res.targets if x["name"] == name), {})
    u = t.get("unit", "°")
    return u if u == "°" else f" {u}"


def _bayes_verifications(res) -> str:
    rows = []
    for r in res.rounds:
        for name, v in r["verification"].items():
            rows.append({"point": r["candidate"], "round": r["round"], "target": name, "n": v["n"],
                         "mean_deg": v["mean_deg"], "sd_deg": v["sd_deg"],
                         "ci_low_deg": (v["ci_deg"] or [None, None])[0],
                         "ci_high_deg": (v["ci_deg"] or [None, None])[1], "error_deg": v["error_deg"],
                         "decision": v.get("decision", "verified" if v["verified"] else "not verified"),
                         "noise": _noise_used(v)})
    if not rows:
        return "<p>No point was predicted within tolerance, so none was verified.</p>"
    return ("<h3>Replicated verifications</h3><p>Each point the surrogate predicts within every "
            "tolerance is rerun with its own seeds, in batches, until the 90 % repeated interval "
            "of (mean − target) lies inside ±tolerance (verified) or wholly outside (different), or "
            "<code>max_replicates</code> runs are in (undecided). Noise: the answer's own sd when "
            "Bartlett's test rejects one noise over the box, else the pooled sd.</p>"
            + _table_html(pd.DataFrame(rows)))


def identifiability_plot(rec: dict, path: Path) -> Path:
    """The singular values of the scaled sensitivity matrix against the noise line (1), and
    the factor components of every direction (unresolved ones in red)."""
    import numpy as np

    sv = np.asarray(rec["singular_values"], float)
    names = rec["factors"]
    S = np.asarray(rec["sensitivity"], float)
    _, _, vt = np.linalg.svd(S, full_matrices=True)
    fig = Figure(figsize=(9, 3.6), layout="constrained")
    ax = fig.add_subplot(1, 2, 1)
    shown = np.maximum(sv, 1e-3)
    ax.bar(range(1, len(sv) + 1), shown, color=["tab:red" if v < 1 else "tab:green" for v in sv])
    ax.axhline(1.0, color="k", ls="--", lw=1, label="noise (1)")
    ax.set_yscale("log")
    ax.set_xticks(range(1, len(sv) + 1))
    ax.set_xlabel("direction (singular value order)")
    ax.set_ylabel("response change across the box / noise sd")
    ax.set_title(f"{rec['n_unresolved']} unresolved of {len(sv)}")
    ax.legend(fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    w = 0.8 / max(len(sv), 1)
    for j in range(len(sv)):
        v = vt[j] if vt.shape[0] > j else np.zeros(len(names))
        v = v if v[int(np.argmax(np.abs(v)))] > 0 else -v
        ax2.bar(np.arange(len(names)) + (j - (len(sv) - 1) / 2) * w, v, width=w,
                color="tab:red" if sv[j] < 1 else "tab:green", alpha=0.5 + 0.5 * (j == len(sv) - 1),
                label=f"direction {j + 1}" + (" (unresolved)" if sv[j] < 1 else ""))
    ax2.axhline(0, color="k", lw=0.5)
    ax2.set_xticks(range(len(names)))
    ax2.set_xticklabels(names)
    ax2.set_ylabel("component (range-scaled)")
    ax2.legend(fontsize=7)
    ax2.set_title("directions")
    fig.savefig(path, dpi=100)
    return path


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in str(name))


def identifiability_section(rec: dict, png: str = "identifiability.png", target: str | None = None) -> str:
    """How well the responses pin the factors at the best point (words and the picture)."""
    at = ", ".join(f"{k} = {v:.4g}" for k, v in (rec.get("at") or {}).items())
    sv = ", ".join(f"{v:.3g}" for v in rec["singular_values"])
    items = "".join(f"<li>{html.escape(u['words'])} (singular value {u['singular_value']:.2g})</li>"
                    for u in rec["unresolved"])
    head = f"Identifiability: {html.escape(target)}" if target else "Identifiability"
    return (f"<h2>{head}</h2>"
            f"<p>At the best point ({html.escape(at)}), from the {html.escape(rec.get('surrogate', ''))}: "
            "the sensitivity of each response to each factor, times the factor's range, divided by "
            "the response's noise sd. " + _sensitivity_words(rec) + "Singular values: " + sv + ". "
            f"<b>{rec['n_unresolved']} unresolved direction(s)</b>: moves across the whole box along "
            "them change every response by less than its noise.</p>"
            + (f"<ul>{items}</ul>" if items else "<p>Every direction is resolved.</p>")
            + _rank_words(rec)
            + f'<p><img src="{html.escape(png)}"></p>')


def _sensitivity_words(rec: dict) -> str:
    """Each response's row of S in words: which factor moves it most (the question "which
    factors matter" of a screening, answered at the best point)."""
    out = []
    for resp, row in zip(rec.get("responses") or [], rec.get("sensitivity") or []):
        order = sorted(range(len(row)), key=lambda i: -abs(row[i]))
        parts = ", ".join(f"{html.escape(str(rec['factors'][i]))} {row[i]:+.3g}" for i in order)
        out.append(f"A move across each factor's range changes {html.escape(str(resp))} by "
                   f"(noise sd): {parts}. ")
    return "".join(out)


def _rank_words(rec: dict) -> str:
    """When there are fewer responses than factors the unresolved directions are there
    whatever the runs: say so, and that the listed ones are one basis of that subspace."""
    m, n = len(rec.get("responses") or []), len(rec.get("factors") or [])
    if not m or m >= n:
        return ""
    return (f"<p>{m} response(s) for {n} factors: at least {n - m} direction(s) stay unresolved "
            "whatever the runs, as one angle pins one combination of the factors. The directions "
            "listed span that subspace (any combination of them is as unresolved) and are named "
            "by their larger components. More responses resolve them: several tests, one "
            "parameter set (docs/calibrate.md, \"Several tests\").</p>")


def intervals_plot(res, rec: dict, path: Path, samples=None) -> Path:
    """1-D and 2-D marginals of the posterior draws (``samples``, else ``res.interval_samples``)
    with the 90 % intervals and the best point."""
    import numpy as np

    names = list(rec["factors"])
    d = len(names)
    X = np.asarray(res.interval_samples if samples is None else samples, float)
    by = {f.name: f for f in res.factors}
    lows = [by[n].low for n in names]
    highs = [by[n].high for n in names]
    size = 2.3 * d + 0.8
    fig = Figure(figsize=(size, size), layout="constrained")
    for i in range(d):
        for j in range(i + 1):
            ax = fig.add_subplot(d, d, i * d + j + 1)
            f = rec["factors"][names[j]]
            if i == j:
                ax.hist(X[:, i], bins=30, range=(lows[i], highs[i]), color="tab:blue", alpha=0.7)
                ax.axvspan(f["low"], f["high"], color="tab:orange", alpha=0.2)
                if "best" in f:
                    ax.axvline(f["best"], color="tab:red", lw=1.5)
                ax.set_yticks([])
                ax.set_xlim(lows[i], highs[i])
            else:
                ax.plot(X[:, j], X[:, i], ".", ms=1.5, color="tab:blue", alpha=0.3)
                fi = rec["factors"][names[i]]
                if "best" in f and "best" in fi:
                    ax.plot(f["best"], fi["best"], "*", color="tab:red", ms=10)
                ax.set_xlim(lows[j], highs[j])
                ax.set_ylim(lows[i], highs[i])
            if i == d - 1:
                ax.set_xlabel(names[j])
            if j == 0 and i != j:
                ax.set_ylabel(names[i])
    fig.suptitle(f"Posterior of the factors ({len(X)} draws; shaded: 90 % interval; star: best)")
    fig.savefig(path, dpi=100)
    return path


def intervals_section(rec: dict, png: str = "intervals.png", target: str | None = None) -> str:
    """The 90 % credible interval of each factor."""
    rows = [{"factor": n, "low (5 %)": f["low"], "median": f["median"], "high (95 %)": f["high"],
             "best": f.get("best"), "width / range": f["width_fraction_of_range"]}
            for n, f in rec["factors"].items()]
    held = ", ".join(f"{k} = {v:.4g}" for k, v in (rec.get("held") or {}).items())
    head = "Credible intervals (90 %)" + (f": {html.escape(target)}" if target else "")
    return (f"<h2>{head}</h2>"
            f"<p>{html.escape(rec['method'])}; {rec['samples']} draws, acceptance {rec['acceptance']:.2f}. "
            f"Likelihood: {html.escape(rec['likelihood'])}."
            + (f" Held at their centre (no interval): {html.escape(held)}." if held else "")
            + "</p>" + _table_html(pd.DataFrame(rows)) + _joint_text(rec.get("joint"))
            + f'<p><img src="{html.escape(png)}"></p>')


def _joint_text(joint: dict | None) -> str:
    """The joint posterior's share of the box (``intervals.joint``), which the 1-D
    intervals hide."""
    if not joint or not math.isfinite(joint.get("box_volume_fraction", math.nan)):
        return ""
    return (f"<p>Jointly, {joint['mass']:.0%} of the draws lie in "
            f"{joint['box_volume_fraction']:.1%} of the factor box ({joint['cells_per_factor']} "
            f"cells per factor; as many draws spread evenly: {joint['even_reference']:.1%}); "
            f"generalized sd {joint['generalized_sd']:.3f} of the ranges (0.289 spread evenly).</p>")
