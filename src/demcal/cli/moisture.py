"""CLI verbs `demcal moisture fit|predict`: a thin layer over :mod:`demcal.moisture`."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.table import Table

from demcal.cli.doe import _console, _echo_json, _float, _fmt, _parse_pairs, _warn
from demcal.cli._paths import out_file
from demcal.errors import InputError

moisture_app = typer.Typer(help="Angle of repose against moisture content: fit, predict, chain to parameters.",
                           no_args_is_help=True)


def _fit_from_csv(data: Path, moisture_col, aor_col, models, basis):
    from demcal.moisture import MODELS, fit_moisture, read_moisture_table

    cm, aor, _, _ = read_moisture_table(data, moisture=moisture_col, aor=aor_col)
    if models is None:
        names = ["linear", "exponential"]
    else:
        names = [n.strip() for n in models.split(",") if n.strip()]
        if not names:
            raise InputError(f"--models {models!r}: give at least one of {', '.join(MODELS)}")
    bad = [m for m in names if m not in MODELS]
    if bad:
        raise InputError(f"unknown moisture model(s) {', '.join(bad)} (choose from {', '.join(MODELS)})")
    return fit_moisture(cm, aor, models=names, basis=basis), cm, aor


def _fit_table(analysis) -> Table:
    t = Table(title=f"AoR vs moisture ({analysis.basis} basis)")
    for c in ("model", "equation", "std. errors", "R²", "RMSE", "AIC", ""):
        t.add_column(c, justify="left" if c in ("model", "equation", "std. errors", "") else "right")
    for name, f in analysis.fits.items():
        se = ", ".join(f"{k} ± {_fmt(v, 3)}" for k, v in f.std_errors.items())
        t.add_row(name, f.equation(), se, _fmt(f.r_squared, 4), _fmt(f.rmse, 4), _fmt(f.aic, 5),
                  "chosen (lowest AIC)" if name == analysis.best else "")
    return t


@moisture_app.command("fit")
def fit(
    data: Path = typer.Argument(..., help="CSV with a moisture column and an AoR column (degrees)."),
    moisture_col: Optional[str] = typer.Option(None, "--moisture-col", help="Moisture column (default: moisture, moisture_content, cm or mc)."),
    aor_col: Optional[str] = typer.Option(None, "--aor-col", help="AoR column (default: aor_deg, angle_deg, aor or angle)."),
    models: Optional[str] = typer.Option(None, "--models", help="Comma-separated: linear, exponential, exponential_offset (default: linear,exponential)."),
    basis: str = typer.Option("wet", "--basis", help="Moisture basis of the data: wet or dry."),
    save: Optional[Path] = typer.Option(None, "--save", help="Write the fits as JSON (for predict)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the data and the fitted curves."),
    as_json: bool = typer.Option(False, "--json", help="Print the fits as JSON."),
) -> None:
    """Fit linear and exponential AoR–moisture models; choose by AIC."""
    from demcal.jsonio import write_json
    from demcal.moisture import analysis_to_json, plot_moisture_fit

    out_file(save, "--save")
    out_file(plot, "--plot")
    analysis, cm, aor = _fit_from_csv(data, moisture_col, aor_col, models, basis)
    if save is not None:
        write_json(save, analysis_to_json(analysis))
    if plot is not None:
        plot_moisture_fit(analysis, cm, aor, plot)
    if as_json:
        _echo_json(analysis.to_dict())
        return
    con = _console()
    con.print(_fit_table(analysis))
    for n in analysis.notes:
        con.print(f"note: {n}")


@moisture_app.command("predict")
def predict(
    source: Path = typer.Argument(..., help="Moisture data CSV, or a fit JSON from `moisture fit --save`."),
    moisture: str = typer.Option(..., "--moisture", "-m", help="Moisture content, in the data's units and basis."),
    model: str = typer.Option("auto", "--model", help="auto (lowest AIC), linear, exponential or exponential_offset."),
    level: float = typer.Option(0.95, "--level", help="Level of the prediction interval."),
    rsm: Optional[Path] = typer.Option(None, "--rsm", help="Response-surface model JSON: also find DEM parameters for the predicted AoR."),
    fix: Optional[List[str]] = typer.Option(None, "--fix", help="With --rsm: hold a factor, NAME=VALUE."),
    solutions: int = typer.Option(5, "--solutions", "-n", help="With --rsm: distinct parameter sets."),
    moisture_col: Optional[str] = typer.Option(None, "--moisture-col", help="Moisture column of a CSV source."),
    aor_col: Optional[str] = typer.Option(None, "--aor-col", help="AoR column of a CSV source."),
    models: Optional[str] = typer.Option(None, "--models", help="Models to fit from a CSV source."),
    basis: str = typer.Option("wet", "--basis", help="Moisture basis of a CSV source."),
    as_json: bool = typer.Option(False, "--json", help="Print the prediction as JSON."),
) -> None:
    """Predict the AoR at a moisture content; with --rsm, the DEM parameters that give it."""
    from demcal.config.base import check_readable_file
    from demcal.moisture import analysis_from_json, predict_aor

    if source.suffix.lower() == ".json":
        from demcal.jsonio import read_json

        check_readable_file(source, "fit JSON file")
        d = read_json(source, "fit JSON file")
        analysis = analysis_from_json(d, str(source))
    else:
        analysis, _, _ = _fit_from_csv(source, moisture_col, aor_col, models, basis)
    pred = predict_aor(analysis, _float(moisture, "--moisture"), model=model, level=level)
    warnings = []
    if pred.extrapolated:
        lo, hi = analysis.fits[pred.model].moisture_range
        warnings.append(f"moisture {pred.moisture:g} is outside the fitted data's range [{lo:g}, {hi:g}]: extrapolation")
    out = {**pred.to_dict(), "basis": analysis.basis}
    opt = None
    if rsm is not None:
        from demcal.doe.model import ResponseModel
        from demcal.doe.optimize import optimize

        m = ResponseModel.load(rsm)
        fixed = {k: _float(v, f"--fix {k}") for k, v in _parse_pairs(fix, "--fix").items()}
        opt = optimize(m, pred.aor_deg, n_solutions=solutions, fixed=fixed)
        warnings.extend(opt.warnings)
        out.update({"solutions": opt.to_dict()["solutions"], "family": opt.to_dict()["family"],
                    "notes": opt.notes})
    out["warnings"] = warnings
    for w in warnings:
        _warn(w)
    if as_json:
        _echo_json(out)
        return
    con = _console()
    con.print(f"moisture {pred.moisture:g} ({analysis.basis} basis) → AoR {pred.aor_deg:.3f}° "
              f"[{pred.level:.0%} prediction interval {pred.lower_deg:.3f}–{pred.upper_deg:.3f}°] "
              f"({pred.model} model: {analysis.fits[pred.model].equation()})")
    if opt is not None:
        names = m.factor_names
        t = Table(title=f"DEM parameters for {m.response} = {pred.aor_deg:.3f}")
        t.add_column("#", justify="right")
        for n in names:
            t.add_column(n, justify="right")
        t.add_column("predicted", justify="right")
        t.add_column("desirability", justify="right")
        for i, s in enumerate(opt.solutions, 1):
            t.add_row(str(i), *[_fmt(s.factors[n]) for n in names], _fmt(s.predicted[m.response]),
                      f"{s.desirability:.4f}")
        con.print(t)
        for n in opt.notes:
            con.print(f"note: {n}")


def register(app: typer.Typer) -> None:
    """Add `demcal moisture ...` to the root app."""
    app.add_typer(moisture_app, name="moisture")
