"""CLI verbs `demcal doe design|analyze|optimize`: a thin layer over :mod:`demcal.doe`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from rich.table import Table

from demcal.cli._paths import out_dir, out_file
from demcal.errors import InputError

doe_app = typer.Typer(help="Designed experiments: Plackett-Burman / Box-Behnken designs, "
                           "screening and response-surface analysis, desirability optimizer.",
                      no_args_is_help=True)


def _fmt(v, digits: int = 5) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        if math.isnan(v):
            return "—"
        if math.isinf(v):
            return "inf"
        return f"{v:.{digits}g}"
    return str(v)


def _p(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return "<0.0001" if v < 1e-4 else f"{v:.4f}"


def _echo_json(obj) -> None:
    """Print ``obj`` as strict JSON (NaN/inf as null; :mod:`demcal.jsonio`)."""
    from demcal.jsonio import dumps

    typer.echo(dumps(obj))


def _console() -> Console:
    """A rich console; wide enough for the tables when the output is not a terminal."""
    con = Console()
    if not con.is_terminal and con.width < 140:
        con = Console(width=140)
    return con


def _warn(msg: str) -> None:
    typer.echo(f"warning: {msg}", err=True)


def _split_names(s: Optional[str]) -> Optional[list[str]]:
    if s is None:
        return None
    names = [n.strip() for n in s.split(",") if n.strip()]
    if not names:
        raise InputError("--factors needs comma-separated factor names")
    return names


@doe_app.command("design")
def design(
    kind: str = typer.Argument(..., help="Design type: pb (Plackett-Burman) or bbd (Box-Behnken)."),
    factors_file: Path = typer.Argument(..., help="Factors TOML ([[factors]] name, unit, low, high, center)."),
    out: Path = typer.Option(..., "--out", "-o", help="Design CSV to write."),
    runs: Optional[int] = typer.Option(None, "--runs", help="PB runs: 8, 12, 16, 20 or 24 (default: fewest that fit)."),
    center_points: Optional[int] = typer.Option(None, "--center-points", help="Centre runs per replicate."),
    replicates: Optional[int] = typer.Option(None, "--replicates", help="Copies of the design."),
    randomize: Optional[bool] = typer.Option(None, "--randomize/--no-randomize", help="Randomise the run order."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed for run order and packing seeds."),
    factors: Optional[str] = typer.Option(None, "--factors", help="Comma-separated subset of factors (e.g. the significant ones for bbd)."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary."),
    force: bool = typer.Option(False, "--force", help="Build a table larger than half the available memory, or with factor boxes past the plausible ranges, anyway."),
) -> None:
    """Write a Plackett-Burman or Box-Behnken design table (actual units, packing seeds)."""
    from demcal.doe.designs import box_behnken, plackett_burman
    from demcal.doe.factors import load_factors
    from demcal.doe.tables import write_csv

    if kind not in ("pb", "bbd"):
        raise InputError(f"design type must be pb or bbd, got {kind!r}")
    out_file(out, "--out")
    fs, spec = load_factors(factors_file, force=force)
    subset = _split_names(factors) or (spec.factors if kind == "bbd" else None)
    if subset:
        by = {f.name: f for f in fs}
        unknown = [n for n in subset if n not in by]
        if unknown:
            raise InputError(f"unknown factor(s) {', '.join(unknown)} (in {factors_file}: {', '.join(by)})")
        fs = [by[n] for n in subset]
    reps = replicates if replicates is not None else spec.replicates
    rnd = randomize if randomize is not None else spec.randomize
    sd = seed if seed is not None else spec.seed
    if kind == "pb":
        cp = center_points if center_points is not None else spec.pb_center_points
        df = plackett_burman(fs, runs if runs is not None else spec.pb_runs, center_points=cp,
                             replicates=reps, randomize=rnd, seed=sd, force=force)
    else:
        if runs is not None:
            raise InputError("--runs applies to pb designs only")
        cp = center_points if center_points is not None else spec.center_points
        df = box_behnken(fs, cp, replicates=reps, randomize=rnd, seed=sd, force=force)
    write_csv(df, out)
    summary = {"design": kind, "out": str(out), "n_runs": int(len(df)),
               "factors": [f.name for f in fs],
               "dummy_columns": [c for c in df.columns if c.startswith("dummy_")],
               "center_points": int((df["point_type"] == 0).sum()), "randomized": bool(rnd), "seed": sd}
    if as_json:
        _echo_json(summary)
        return
    con = _console()
    t = Table(title=f"{'Plackett-Burman' if kind == 'pb' else 'Box-Behnken'} design → {out}")
    t.add_column("factor")
    t.add_column("unit")
    t.add_column("low", justify="right")
    t.add_column("middle", justify="right")
    t.add_column("high", justify="right")
    for f in fs:
        t.add_row(f.name, f.unit, _fmt(f.low), _fmt(f.middle_level), _fmt(f.high))
    con.print(t)
    con.print(f"{len(df)} runs ({summary['center_points']} centre points"
              + (f", dummy columns {', '.join(summary['dummy_columns'])}" if summary["dummy_columns"] else "")
              + ("" if not rnd else ", randomised order") + ")")


def _load_results(path: Path, response: str, factors: Optional[str], factors_file: Optional[Path]):
    from demcal.doe.factors import load_factors
    from demcal.doe.tables import read_csv

    df = read_csv(path)
    names = _split_names(factors)
    fs = None
    if factors_file is not None:
        fs, _ = load_factors(factors_file)
        if names:
            by = {f.name: f for f in fs}
            unknown = [n for n in names if n not in by]
            if unknown:
                raise InputError(f"unknown factor(s) {', '.join(unknown)} (in {factors_file})")
            fs = [by[n] for n in names]
        else:
            fs = [f for f in fs if f.name in df.columns]  # a BBD uses a subset of the PB factors
            if not fs:
                raise InputError(f"{path}: none of the factors of {factors_file} is a column")
    return df, (fs if fs is not None else names)


@doe_app.command("analyze")
def analyze(
    kind: str = typer.Argument(..., help="screening (main effects) or rsm (quadratic response surface)."),
    results: Path = typer.Argument(..., help="Results CSV: factor columns (actual units) and the response."),
    response: str = typer.Option(..., "--response", "-r", help="Response column."),
    factors: Optional[str] = typer.Option(None, "--factors", help="Comma-separated factor columns (default: inferred)."),
    factors_file: Optional[Path] = typer.Option(None, "--factors-file", help="Factors TOML giving the factor box (default: the data's range)."),
    alpha: float = typer.Option(0.05, "--alpha", help="Significance level."),
    method: str = typer.Option("auto", "--method", help="screening: auto, ols or lenth."),
    reduce: bool = typer.Option(False, "--reduce", help="rsm: backward-eliminate terms (hierarchical)."),
    alpha_remove: float = typer.Option(0.1, "--alpha-remove", help="rsm: p above which --reduce drops a term."),
    save_model: Optional[Path] = typer.Option(None, "--save-model", help="Write the fitted model as JSON."),
    plots: Optional[Path] = typer.Option(None, "--plots", help="Folder for PNG plots."),
    as_json: bool = typer.Option(False, "--json", help="Print the results as JSON."),
) -> None:
    """Analyse a screening or response-surface experiment."""
    from demcal.doe.analysis import analyze_screening, fit_response_surface

    if kind not in ("screening", "rsm"):
        raise InputError(f"analysis must be screening or rsm, got {kind!r}")
    _level(alpha, "--alpha")
    _level(alpha_remove, "--alpha-remove")
    out_file(save_model, "--save-model")
    out_dir(plots, "--plots")
    df, fs = _load_results(results, response, factors, factors_file)
    if kind == "screening":
        res = analyze_screening(df, response, fs, alpha=alpha, method=method)
        model = res.model
        if plots is not None:
            from demcal.doe.plots import main_effects_plot, pareto_chart
            pareto_chart(res, plots / "pareto.png")
            main_effects_plot(df, response, res.factors, plots / "main_effects.png")
        out = res.to_dict()
    else:
        res = fit_response_surface(df, response, fs, reduce=reduce, alpha_remove=alpha_remove)
        model = res.model
        if plots is not None:
            from demcal.doe.plots import contour_plots, residual_plots, surface_plots
            if len(model.factors) >= 2:
                contour_plots(model, plots / "contours.png", points=df)
                surface_plots(model, plots / "surfaces.png")
            residual_plots(res, plots / "residuals.png")
        out = res.to_dict()
    if save_model is not None:
        model.save(save_model)
    if as_json:
        _echo_json(out)
        return
    con = _console()
    if kind == "screening":
        t = Table(title=f"Screening of {response} ({res.n_runs} runs, "
                        f"{'Lenth PSE' if res.method == 'lenth' else f'{res.df_error:g} error df'})")
        for c in ("factor", "effect", "coef", "SE coef", "t", "p", "contrib. %", ""):
            t.add_column(c, justify="left" if c in ("factor", "") else "right")
        for n in res.ranking:
            t.add_row(n, _fmt(res.effects[n]), _fmt(res.coefficients[n]), _fmt(res.std_errors[n]),
                      _fmt(res.t_values[n], 4), _p(res.p_values[n]), _fmt(res.contributions[n], 3),
                      "significant" if n in res.significant else "")
        con.print(t)
        con.print(f"significant at α = {alpha:g}: {', '.join(res.significant) or 'none'}")
        if res.curvature_p is not None:
            con.print(f"curvature (centre points) p = {_p(res.curvature_p)}")
    else:
        t = Table(title=f"Analysis of variance: {response}")
        for c in ("source", "DF", "Adj SS", "Adj MS", "F", "p"):
            t.add_column(c, justify="left" if c == "source" else "right")
        for row in out["anova"]:
            src = ("  " + row["source"]) if row["kind"] == "term" else row["source"]
            t.add_row(src, str(row["df"]), _fmt(row["ss"]), _fmt(row["ms"]), _fmt(row["f"], 4), _p(row["p"]))
        con.print(t)
        t2 = Table(title="Coded coefficients")
        for c in ("term", "coef", "SE coef", "t", "p", "VIF"):
            t2.add_column(c, justify="left" if c == "term" else "right")
        for row in out["coded_table"]:
            t2.add_row(row["term"], _fmt(row["coef"]), _fmt(row["se"]), _fmt(row["t"], 4), _p(row["p"]),
                       _fmt(row["vif"], 3))
        con.print(t2)
        con.print(f"S = {_fmt(res.s)}   R² = {_fmt(res.r_squared)}   adj R² = {_fmt(res.adj_r_squared)}   "
                  f"pred R² = {_fmt(res.pred_r_squared)}   CV = {_fmt(res.cv_percent, 3)} %")
        con.print(res.lack_of_fit_note + (f", p = {_p(res.lack_of_fit_p)}" if res.lack_of_fit_p is not None else ""))
        if res.removed_terms:
            con.print(f"removed terms: {', '.join(res.removed_terms)}")
        con.print(f"uncoded: {model.equation()}")
    for n in out.get("notes", []):
        con.print(f"note: {n}")
    if save_model is not None:
        con.print(f"model saved to {save_model}")


def _parse_pairs(items: Optional[List[str]], what: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for it in items or []:
        k, sep, v = it.partition("=")
        if not sep or not k.strip() or not v.strip():
            raise InputError(f"{what} must look like NAME=VALUE, got {it!r}")
        out[k.strip()] = v.strip()
    return out


#: Most solutions `doe optimize` returns, and most steps of a steepest-ascent path: each is
#: one row to run (a DEM simulation); thousands are already more than any campaign runs.
MAX_SOLUTIONS = 1000
MAX_PATH_STEPS = 10_000


def _level(v: float, what: str) -> float:
    """A significance level: a number strictly between 0 and 1."""
    if not (math.isfinite(v) and 0.0 < v < 1.0):
        raise InputError(f"{what} = {v:g}: a significance level lies strictly between 0 and 1")
    return v


def _count(n: int, what: str, limit: int) -> int:
    """Refuse a count above ``limit`` (the library refuses one below 1)."""
    if n > limit:
        raise InputError(f"{what} {n:g} is more than the limit {limit:g} (each one is a run "
                         "to simulate)")
    return n


def _float(s: str, what: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise InputError(f"{what}: not a number: {s!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{what}: must be finite, got {s!r}")
    return v


@doe_app.command("optimize")
def optimize_cmd(
    models: List[Path] = typer.Argument(..., help="Saved model JSON file(s) (from analyze --save-model)."),
    target: Optional[List[str]] = typer.Option(None, "--target", "-t", help="Target VALUE (one model) or RESPONSE=VALUE; repeatable."),
    maximize: Optional[List[str]] = typer.Option(None, "--maximize", help="Response to maximize; repeatable."),
    minimize: Optional[List[str]] = typer.Option(None, "--minimize", help="Response to minimize; repeatable."),
    importance: Optional[List[str]] = typer.Option(None, "--importance", help="RESPONSE=R (default 1)."),
    fix: Optional[List[str]] = typer.Option(None, "--fix", help="Hold a factor: NAME=VALUE (actual units); repeatable."),
    solutions: int = typer.Option(5, "--solutions", "-n", help="Distinct solutions to return."),
    starts: int = typer.Option(24, "--starts", help="Multi-start points."),
    sweep: Optional[str] = typer.Option(None, "--sweep", help="Factor stepped along in the family of solutions."),
    family: bool = typer.Option(True, "--family/--no-family", help="Report a one-parameter family when one target leaves factors free."),
    seed: int = typer.Option(0, "--seed", help="Seed of the starting points (>= 0)."),
    as_json: bool = typer.Option(False, "--json", help="Print the solutions as JSON."),
    force: bool = typer.Option(False, "--force", help="Lift the time and memory limits of the search."),
) -> None:
    """Find factor settings that give the target response(s) (Derringer–Suich desirability)."""
    from demcal.doe.model import ResponseModel
    from demcal.doe.optimize import MAX_SECONDS, Goal, optimize
    from demcal.plausible import check_angle, is_angle_response

    _count(solutions, "--solutions", MAX_SOLUTIONS)
    ms = [ResponseModel.load(p) for p in models]
    names = [m.response for m in ms]
    if len(set(names)) != len(names):
        raise InputError("two models of the same response given")
    imp = {k: _float(v, f"--importance {k}") for k, v in _parse_pairs(importance, "--importance").items()}
    goals: list[Goal] = []
    for t in target or []:
        if "=" in t:
            k, _, v = t.partition("=")
            k = k.strip()
        elif len(ms) == 1:
            k, v = names[0], t
        else:
            raise InputError("with several models write --target RESPONSE=VALUE")
        value = _float(v, "--target")
        if is_angle_response(k):
            check_angle(value, f"--target {k}")
        goals.append(Goal(response=k, goal="target", target=value, importance=imp.get(k, 1.0)))
    for g, items in (("maximize", maximize), ("minimize", minimize)):
        for k in items or []:
            goals.append(Goal(response=k, goal=g, importance=imp.get(k, 1.0)))
    if not goals:
        raise InputError("give a goal: --target VALUE, --maximize RESPONSE or --minimize RESPONSE")
    seen = [g.response for g in goals]
    if len(set(seen)) != len(seen):
        raise InputError("one goal per response")
    fixed = {k: _float(v, f"--fix {k}") for k, v in _parse_pairs(fix, "--fix").items()}
    res = optimize(ms, goals, n_starts=starts, n_solutions=solutions, seed=seed, fixed=fixed,
                   family=None if family else False, sweep=sweep,
                   max_seconds=None if force else MAX_SECONDS)
    for w in res.warnings:
        _warn(w)
    out = res.to_dict()
    if as_json:
        _echo_json(out)
        return
    con = _console()
    fnames = ms[0].factor_names
    t = Table(title="Solutions (best first)")
    t.add_column("#", justify="right")
    for n in fnames:
        t.add_column(n, justify="right")
    for n in names:
        t.add_column(f"{n} (pred.)", justify="right")
    t.add_column("desirability", justify="right")
    for i, s in enumerate(res.solutions, 1):
        t.add_row(str(i), *[_fmt(s.factors[n]) for n in fnames], *[_fmt(s.predicted[n]) for n in names],
                  f"{s.desirability:.4f}")
    con.print(t)
    for n, (lo, hi) in res.reachable.items():
        con.print(f"{n}: reachable range over the box [{_fmt(lo)}, {_fmt(hi)}]")
    if res.family is not None and res.family.points:
        ft = Table(title=f"Family of exact solutions ({res.goals[0].response} = {_fmt(res.family.target)}), "
                         f"stepping {res.family.sweep}")
        for n in fnames:
            ft.add_column(n, justify="right")
        for p in res.family.points:
            ft.add_row(*[_fmt(p[n]) for n in fnames])
        con.print(ft)
    for n in res.notes:
        con.print(f"note: {n}")


@doe_app.command("steepest")
def steepest(
    model_file: Path = typer.Argument(..., help="Saved first-order model (analyze screening --save-model)."),
    out: Path = typer.Option(..., "--out", "-o", help="CSV of the path points to run."),
    steps: int = typer.Option(5, "--steps", help="Steps after the box centre."),
    step: float = typer.Option(0.25, "--step", help="Coded step of the factor with the largest effect."),
    toward: Optional[str] = typer.Option(None, "--toward", help="Target response: go up or down towards it (default: up)."),
    descent: bool = typer.Option(False, "--descent", help="Go down instead of up."),
    leave_box: bool = typer.Option(False, "--leave-box", help="Let the path leave the factor box."),
    factors: Optional[str] = typer.Option(None, "--factors", help="Move only these factors (e.g. the significant ones); the others stay at the centre."),
    as_json: bool = typer.Option(False, "--json", help="Print the path as JSON."),
) -> None:
    """Path of steepest ascent/descent from the box centre along a first-order model."""
    from demcal.doe.designs import steepest_ascent
    from demcal.doe.model import ResponseModel
    from demcal.doe.tables import write_csv

    _count(steps, "--steps", MAX_PATH_STEPS)
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"--step must be a positive coded step, got {step:g}")
    out_file(out, "--out")
    m = ResponseModel.load(model_file)
    lin = {n: m.coded_coefficients.get(n, 0.0) for n in m.factor_names}
    moving = _split_names(factors)
    if moving:
        unknown = [n for n in moving if n not in lin]
        if unknown:
            raise InputError(f"unknown factor(s) {', '.join(unknown)} (model: {', '.join(lin)})")
        lin = {n: (v if n in moving else 0.0) for n, v in lin.items()}
    direction = -1.0 if descent else 1.0
    if toward is not None:
        centre = float(m.predict_coded([[0.0] * len(m.factors)])[0])
        direction = 1.0 if _float(toward, "--toward") >= centre else -1.0
    path = steepest_ascent(lin, m.factors, n_steps=steps, step=step, direction=direction,
                           stay_in_box=not leave_box)
    path[f"{m.response}_predicted"] = m.predict(path[m.factor_names])
    write_csv(path, out)
    if as_json:
        _echo_json({"direction": "ascent" if direction > 0 else "descent",
                    "path": path.to_dict(orient="records")})
        return
    con = _console()
    t = Table(title=f"Steepest {'ascent' if direction > 0 else 'descent'} of {m.response} → {out}")
    for c in path.columns:
        t.add_column(str(c), justify="right")
    for row in path.itertuples(index=False):
        t.add_row(*[_fmt(float(v)) for v in row])
    con.print(t)


def register(app: typer.Typer) -> None:
    """Add `demcal doe ...` to the root app."""
    app.add_typer(doe_app, name="doe")
