"""PNG plots of designed-experiment analyses (matplotlib, no display needed).

Figures are built with :class:`matplotlib.figure.Figure` directly (Agg canvas), so nothing
touches pyplot's global state or needs a display.
"""

from __future__ import annotations

from itertools import combinations
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy import stats

from demcal.doe.analysis import ResponseSurfaceResult, ScreeningResult, prepare
from demcal.doe.model import ResponseModel
from demcal.errors import InputError


def _save(fig: Figure, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=120)
    return p


def _label(f) -> str:
    return f"{f.name} [{f.unit}]" if f.unit and f.unit != "-" else f.name


def pareto_chart(result: ScreeningResult, path: str | Path, *, title: str | None = None) -> Path:
    """Pareto chart of standardized effects |t| with the significance line."""
    names = result.ranking[::-1]
    t = np.array([abs(result.t_values[n]) for n in names])
    fig = Figure(figsize=(7, 0.4 * len(names) + 1.8), layout="constrained")
    ax = fig.add_subplot()
    colors = ["tab:red" if n in result.significant else "tab:blue" for n in names]
    ax.barh(names, t, color=colors)
    ax.axvline(result.critical_t, color="k", ls="--", lw=1)
    ax.text(result.critical_t, len(names) - 0.4, f" {result.critical_t:.3g}", va="bottom", fontsize=8)
    how = "Lenth's PSE" if result.method == "lenth" else f"{result.df_error:g} error df"
    ax.set_xlabel(f"standardized effect |t|  (α = {result.alpha:g}, {how})")
    ax.set_title(title or f"Pareto chart of standardized effects: {result.response}")
    return _save(fig, path)


def main_effects_plot(df: pd.DataFrame, response: str, factors=None, path: str | Path = "main_effects.png",
                      *, title: str | None = None) -> Path:
    """Mean response at each level of each factor, one panel per factor, shared y axis."""
    factors, x, y = prepare(df, response, factors)
    k = len(factors)
    ncol = min(k, 4)
    nrow = int(np.ceil(k / ncol))
    fig = Figure(figsize=(2.6 * ncol + 0.6, 2.4 * nrow + 0.8), layout="constrained")
    axes = fig.subplots(nrow, ncol, sharey=True, squeeze=False).ravel()
    for j, f in enumerate(factors):
        levels = np.unique(x[:, j])
        means = [y[x[:, j] == v].mean() for v in levels]
        ax = axes[j]
        ax.plot(levels, means, "o-")
        ax.axhline(y.mean(), color="gray", ls=":", lw=1)
        ax.set_xlabel(_label(f), fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes[k:]:
        ax.set_visible(False)
    axes[0].set_ylabel(f"mean of {response}")
    fig.suptitle(title or f"Main effects: {response}")
    return _save(fig, path)


def _grid(model: ResponseModel, i: int, j: int, hold: Mapping[str, float] | None, n: int = 60):
    fs = model.factors
    centre = {f.name: f.mid for f in fs}
    centre.update(hold or {})
    gi = np.linspace(fs[i].low, fs[i].high, n)
    gj = np.linspace(fs[j].low, fs[j].high, n)
    A, B = np.meshgrid(gi, gj)
    pts = np.tile([centre[f.name] for f in fs], (A.size, 1)).astype(float)
    pts[:, i] = A.ravel()
    pts[:, j] = B.ravel()
    return A, B, model.predict(pts).reshape(A.shape)


def _pairs(model: ResponseModel, pairs):
    names = model.factor_names
    if len(names) < 2:
        raise InputError("contour and surface plots need at least two factors")
    for pair in pairs or []:
        for n in pair:
            if n not in names:
                raise InputError(f"plot pair names an unknown factor {n!r}")
    if pairs is None:
        return list(combinations(range(len(names)), 2))
    return [(names.index(a), names.index(b)) for a, b in pairs]


def contour_plots(model: ResponseModel, path: str | Path, *, pairs: Sequence[tuple[str, str]] | None = None,
                  hold: Mapping[str, float] | None = None, levels: int = 14,
                  points: pd.DataFrame | None = None) -> Path:
    """Contour plot of the fitted response for each pair of factors (others held at ``hold``
    or the box centre); design points overlaid when given."""
    pr = _pairs(model, pairs)
    ncol = min(len(pr), 3)
    nrow = int(np.ceil(len(pr) / ncol))
    fig = Figure(figsize=(4.2 * ncol, 3.6 * nrow), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    fs = model.factors
    for ax, (i, j) in zip(axes, pr):
        A, B, Z = _grid(model, i, j, hold)
        cs = ax.contourf(A, B, Z, levels=levels, cmap="viridis")
        ax.contour(A, B, Z, levels=levels, colors="k", linewidths=0.4)
        fig.colorbar(cs, ax=ax, label=model.response)
        if points is not None and fs[i].name in points and fs[j].name in points:
            ax.plot(points[fs[i].name], points[fs[j].name], "w.", ms=5, clip_on=False)  # projected
        ax.set_xlabel(_label(fs[i]))
        ax.set_ylabel(_label(fs[j]))
    for ax in axes[len(pr):]:
        ax.set_visible(False)
    fig.suptitle(f"Contours of fitted {model.response} (other factors at "
                 f"{'given values' if hold else 'the box centre'})")
    return _save(fig, path)


def surface_plots(model: ResponseModel, path: str | Path, *, pairs: Sequence[tuple[str, str]] | None = None,
                  hold: Mapping[str, float] | None = None) -> Path:
    """3-D surface of the fitted response for each pair of factors."""
    pr = _pairs(model, pairs)
    ncol = min(len(pr), 3)
    nrow = int(np.ceil(len(pr) / ncol))
    fig = Figure(figsize=(4.8 * ncol, 4.4 * nrow))
    fs = model.factors
    for m, (i, j) in enumerate(pr):
        ax = fig.add_subplot(nrow, ncol, m + 1, projection="3d")
        A, B, Z = _grid(model, i, j, hold, n=40)
        ax.plot_surface(A, B, Z, cmap="viridis", linewidth=0, antialiased=True)
        ax.set_xlabel(fs[i].name, fontsize=8)
        ax.set_ylabel(fs[j].name, fontsize=8)
        ax.set_zlabel(model.response, fontsize=8)
        ax.tick_params(labelsize=6)
        ax.set_box_aspect(None, zoom=0.82)  # room for the axis labels inside the panel
    fig.subplots_adjust(left=0.0, right=0.97, bottom=0.02, top=0.92, wspace=0.1)
    fig.suptitle(f"Fitted {model.response}")
    return _save(fig, path)


def residual_plots(result: ResponseSurfaceResult, path: str | Path) -> Path:
    """Four-in-one residual plots: normal probability, versus fits, histogram, versus order."""
    e = result.residuals
    fit = result.fitted
    fig = Figure(figsize=(9, 7), layout="constrained")
    ax = fig.subplots(2, 2)
    (osm, osr), (slope, icpt, _) = stats.probplot(e, dist="norm")
    ax[0, 0].plot(osr, osm, "o", ms=4)
    ax[0, 0].plot(icpt + slope * osm, osm, "r-", lw=1)
    ax[0, 0].set_xlabel("residual")
    ax[0, 0].set_ylabel("normal quantile")
    ax[0, 0].set_title("Normal probability plot")
    ax[0, 1].plot(fit, e, "o", ms=4)
    ax[0, 1].axhline(0, color="gray", lw=1)
    ax[0, 1].set_xlabel(f"fitted {result.model.response}")
    ax[0, 1].set_ylabel("residual")
    ax[0, 1].set_title("Versus fits")
    ax[1, 0].hist(e, bins=max(5, int(np.sqrt(e.size)) + 1))
    ax[1, 0].set_xlabel("residual")
    ax[1, 0].set_title("Histogram")
    ax[1, 1].plot(np.arange(1, e.size + 1), e, "o-", ms=4)
    ax[1, 1].axhline(0, color="gray", lw=1)
    ax[1, 1].set_xlabel("observation order")
    ax[1, 1].set_ylabel("residual")
    ax[1, 1].set_title("Versus order")
    fig.suptitle(f"Residuals of {result.model.response}: R² = {result.r_squared:.4f}")
    return _save(fig, path)
