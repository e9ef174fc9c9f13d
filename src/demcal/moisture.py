"""Angle of repose against moisture content: linear and exponential models.

Models of the AoR θ (degrees, in (0, 90)) against the moisture content ``Cm`` — a mass
fraction in [0, 1] (not a percentage), on a wet or dry basis (the basis is recorded, not
converted):

- ``linear``:              θ = a·Cm + b
- ``exponential``:         θ = a·exp(b·Cm)
- ``exponential_offset``:  θ = a·exp(b·Cm) + c      (needs at least 5 points)

Fitted by least squares (the exponential ones by Levenberg–Marquardt from a log-linear
start). Reported: R² = 1 − RSS/SS_tot, RMSE = √(RSS/n), parameter standard errors from
``s²(JᵀJ)⁻¹`` with ``s² = RSS/(n − p)``, and the Gaussian-likelihood
AIC = n·ln(2π·RSS/n) + n + 2(p + 1) (σ² counted as a parameter; Burnham & Anderson 2002).
The lowest AIC is the preferred model. A prediction at ``Cm0`` has the interval
``ŷ ± t_{n−p, 1−α/2} √(s² + gᵀ C g)`` with ``g = ∂f/∂params`` at ``Cm0`` and ``C`` the
parameter covariance (exact for the linear model, first order for the others).
The study (Luo et al. 2018, eqs. 9-10) fitted the linear and exponential models and found
the exponential one better.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pandas as pd
from scipy import stats
from scipy.optimize import OptimizeWarning, curve_fit

from demcal.doe.tables import read_csv
from demcal.plausible import ANGLE_RANGE_DEG
from demcal.errors import InputError

MODELS = ("linear", "exponential", "exponential_offset")
MIN_POINTS = {"linear": 3, "exponential": 3, "exponential_offset": 5}
MOISTURE_COLUMNS = ("moisture", "moisture_content", "cm", "mc")
AOR_COLUMNS = ("aor_deg", "angle_deg", "aor", "angle")


def _f_linear(x, a, b):
    return a * x + b


def _f_exp(x, a, b):
    return a * np.exp(b * x)


def _f_exp_c(x, a, b, c):
    return a * np.exp(b * x) + c


def _j_linear(x, a, b):
    return np.column_stack([x, np.ones_like(x)])


def _j_exp(x, a, b):
    e = np.exp(b * x)
    return np.column_stack([e, a * x * e])


def _j_exp_c(x, a, b, c):
    e = np.exp(b * x)
    return np.column_stack([e, a * x * e, np.ones_like(x)])


_FUNCS: dict[str, tuple[Callable, Callable, tuple[str, ...]]] = {
    "linear": (_f_linear, _j_linear, ("a", "b")),
    "exponential": (_f_exp, _j_exp, ("a", "b")),
    "exponential_offset": (_f_exp_c, _j_exp_c, ("a", "b", "c")),
}


@dataclass
class MoistureFit:
    """One fitted AoR–moisture model."""

    model: str
    params: dict[str, float]
    std_errors: dict[str, float]
    covariance: np.ndarray
    r_squared: float
    rmse: float
    aic: float
    n: int
    df_resid: int
    s2: float                     # residual variance RSS/(n − p)
    moisture_range: tuple[float, float]
    basis: str = "wet"

    def predict(self, cm) -> np.ndarray:
        """Predicted AoR (degrees) at moisture contents ``cm``."""
        f = _FUNCS[self.model][0]
        return f(np.asarray(cm, dtype=float), *self.params.values())

    def interval(self, cm, level: float = 0.95, kind: str = "prediction") -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the ``level`` prediction (or ``"confidence"``) interval."""
        if not 0 < level < 1:
            raise InputError("interval level must lie between 0 and 1")
        if kind not in ("prediction", "confidence"):
            raise InputError("interval kind must be prediction or confidence")
        x = np.atleast_1d(np.asarray(cm, dtype=float))
        g = _FUNCS[self.model][1](x, *self.params.values())
        var = np.einsum("ij,jk,ik->i", g, self.covariance, g)
        if kind == "prediction":
            var = var + self.s2
        half = stats.t.ppf(0.5 + level / 2, self.df_resid) * np.sqrt(var)
        y = self.predict(x)
        return y - half, y + half

    def equation(self) -> str:
        p = self.params
        if self.model == "linear":
            return f"AoR = {p['a']:.6g}*Cm {'+' if p['b'] >= 0 else '-'} {abs(p['b']):.6g}"
        s = f"AoR = {p['a']:.6g}*exp({p['b']:.6g}*Cm)"
        if self.model == "exponential_offset":
            s += f" {'+' if p['c'] >= 0 else '-'} {abs(p['c']):.6g}"
        return s

    def to_dict(self) -> dict:
        return {"model": self.model, "equation": self.equation(), "params": self.params,
                "std_errors": self.std_errors, "r_squared": self.r_squared, "rmse": self.rmse,
                "aic": self.aic, "n": self.n, "basis": self.basis,
                "moisture_range": list(self.moisture_range)}


@dataclass
class MoistureAnalysis:
    """Every fitted model and the one chosen by AIC."""

    fits: dict[str, MoistureFit]
    best: str
    basis: str
    notes: list[str] = field(default_factory=list)

    @property
    def best_fit(self) -> MoistureFit:
        return self.fits[self.best]

    def to_dict(self) -> dict:
        return {"fits": {k: v.to_dict() for k, v in self.fits.items()}, "best": self.best,
                "basis": self.basis, "notes": self.notes}


def _check_xy(cm, aor) -> tuple[np.ndarray, np.ndarray]:
    try:
        x = np.asarray(cm, dtype=float).ravel()
        y = np.asarray(aor, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError("moisture and AoR values must be numbers") from None
    if x.size != y.size:
        raise InputError(f"{x.size} moisture values but {y.size} AoR values")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise InputError("moisture data contain empty or non-finite values")
    if x.size < 3:
        raise InputError(f"moisture data need at least 3 points, got {x.size}")
    if x.min() < 0:
        raise InputError(f"moisture {x.min():g} is negative: moisture is a fraction in [0, 1]")
    if x.max() > 1:
        hint = " (percent? divide by 100)" if x.max() <= 100 else ""
        raise InputError(f"moisture {x.max():g} is above 1: moisture is a fraction in [0, 1]{hint}")
    lo, hi = ANGLE_RANGE_DEG   # the plausibility table's definition of an angle of repose
    bad = (y <= lo) | (y >= hi)
    if bad.any():
        raise InputError(f"angle of repose {y[bad][0]:g}° is outside (0, 90) degrees")
    if np.ptp(x) == 0:
        raise InputError("all moisture values are equal: no relation to fit")
    if np.ptp(y) == 0:
        raise InputError("all AoR values are equal: no relation to fit")
    return x, y


def fit_model(cm, aor, model: str = "linear", *, basis: str = "wet") -> MoistureFit:
    """Fit one AoR–moisture model (see the module docstring)."""
    if model not in MODELS:
        raise InputError(f"moisture model must be one of {', '.join(MODELS)}, got {model!r}")
    if basis not in ("wet", "dry"):
        raise InputError(f"moisture basis must be wet or dry, got {basis!r}")
    x, y = _check_xy(cm, aor)
    n = x.size
    if n < MIN_POINTS[model]:
        raise InputError(f"the {model} model needs at least {MIN_POINTS[model]} points, got {n}")
    f, jac, names = _FUNCS[model]
    p = len(names)
    if model == "linear":
        J = _j_linear(x, 0, 0)
        params = np.linalg.solve(J.T @ J, J.T @ y)
    else:
        if np.any(y <= 0) and model == "exponential":
            raise InputError("the exponential model needs positive AoR values")
        if model == "exponential":
            b1, a1 = np.polyfit(x, np.log(y), 1)
            p0 = [math.exp(a1), b1]
        else:
            e = fit_model(x, y, "exponential", basis=basis) if np.all(y > 0) else None
            p0 = [e.params["a"] * 0.5, e.params["b"], e.params["a"] * 0.5] if e else [1.0, 0.0, float(y.mean())]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", OptimizeWarning)
                params, _ = curve_fit(f, x, y, p0=p0, jac=jac, maxfev=20000)
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"the {model} fit did not converge: {exc}") from None
    resid = y - f(x, *params)
    rss = float(resid @ resid)
    sst = float(((y - y.mean()) ** 2).sum())
    df = n - p
    s2 = rss / df
    J = jac(x, *params)
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        raise InputError(f"the {model} fit is degenerate (parameters not identifiable)") from None
    aic = n * math.log(2 * math.pi * max(rss, 1e-300) / n) + n + 2 * (p + 1)
    return MoistureFit(model=model, params=dict(zip(names, map(float, params))),
                       std_errors=dict(zip(names, map(float, np.sqrt(np.diag(cov))))),
                       covariance=cov, r_squared=1 - rss / sst if sst > 0 else float("nan"),
                       rmse=math.sqrt(rss / n), aic=aic, n=n, df_resid=df, s2=s2,
                       moisture_range=(float(x.min()), float(x.max())), basis=basis)


def fit_moisture(cm, aor, *, models: Sequence[str] = ("linear", "exponential"),
                 basis: str = "wet") -> MoistureAnalysis:
    """Fit several AoR–moisture models and choose the one with the lowest AIC.

    Parameters
    ----------
    cm : array_like
        Moisture contents, mass fractions in [0, 1].
    aor : array_like
        Angles of repose, degrees in (0, 90) (replicates as separate points).
    models : sequence of str
        Any of ``linear``, ``exponential``, ``exponential_offset``.
    basis : {"wet", "dry"}
        Moisture basis, recorded with the result.
    """
    models = list(models)
    if not models:
        raise InputError("no moisture model to fit: give at least one of "
                         f"{', '.join(MODELS)}")
    dup = sorted({m for m in models if models.count(m) > 1})
    if dup:
        raise InputError(f"moisture model {dup[0]!r} is given twice")
    x, y = _check_xy(cm, aor)
    fits: dict[str, MoistureFit] = {}
    notes: list[str] = []
    for m in models:
        if m in MODELS and x.size < MIN_POINTS[m]:
            notes.append(f"{m} model skipped: needs at least {MIN_POINTS[m]} points")
            continue
        try:
            fits[m] = fit_model(x, y, m, basis=basis)
        except InputError as exc:
            if len(models) == 1:
                raise
            notes.append(f"{m} model skipped: {exc}")
    if not fits:
        raise InputError("no moisture model could be fitted" + (f" ({notes[0]})" if notes else ""))
    best = min(fits, key=lambda k: fits[k].aic)
    return MoistureAnalysis(fits=fits, best=best, basis=basis, notes=notes)


def read_moisture_table(path: str | Path, *, moisture: str | None = None,
                        aor: str | None = None) -> tuple[np.ndarray, np.ndarray, str, str]:
    """Read a CSV of moisture and AoR columns; returns ``(cm, aor, moisture_col, aor_col)``.

    Column names default to the first of ``moisture, moisture_content, cm, mc`` and of
    ``aor_deg, angle_deg, aor, angle`` present (case-insensitive).
    """
    df = read_csv(path)
    lower = {str(c).lower(): c for c in df.columns}

    def pick(given, options, what, flag):
        if given is not None:
            if given not in df.columns:
                raise InputError(f"{path}: no column {given!r} (columns: {', '.join(map(str, df.columns))})")
            return given
        found = [lower[o] for o in options if o in lower]
        if len(found) > 1:
            raise InputError(f"{path}: columns {found[0]!r} and {found[1]!r} could both be the "
                             f"{what} column; name one with {flag}")
        if found:
            return found[0]
        raise InputError(f"{path}: no {what} column (expected one of {', '.join(options)}; or name it)")

    mc = pick(moisture, MOISTURE_COLUMNS, "moisture", "--moisture-col")
    ac = pick(aor, AOR_COLUMNS, "angle-of-repose", "--aor-col")
    if mc == ac:
        raise InputError(f"{path}: column {mc!r} is given as both the moisture and the AoR column")
    vals = []
    for c in (mc, ac):
        conv = pd.to_numeric(df[c], errors="coerce")
        bad = conv.isna() & df[c].notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(f"{path}: column {c!r}: non-numeric cell {df[c].iloc[i]!r} in data row {i + 1}")
        if conv.isna().any():
            i = int(np.flatnonzero(conv.isna().to_numpy())[0])
            raise InputError(f"{path}: column {c!r}: empty cell in data row {i + 1}")
        vals.append(conv.to_numpy(float))
    return vals[0], vals[1], str(mc), str(ac)


FIT_KIND = "demcal.moisture_fit"


def analysis_to_json(analysis: MoistureAnalysis) -> dict:
    """A saveable form of a moisture analysis (with covariances, for prediction intervals)."""
    d = analysis.to_dict()
    d["kind"] = FIT_KIND
    for name, fit in analysis.fits.items():
        d["fits"][name].update({"covariance": fit.covariance.tolist(), "s2": fit.s2, "df_resid": fit.df_resid})
    return d


def analysis_from_json(d: dict, source: str = "moisture fit") -> MoistureAnalysis:
    """Inverse of :func:`analysis_to_json`."""
    if not isinstance(d, dict) or d.get("kind") != FIT_KIND:
        raise InputError(f"{source}: not a demcal moisture fit (kind != {FIT_KIND!r})")
    try:
        fits = {}
        for name, f in d["fits"].items():
            if name not in MODELS:
                raise InputError(f"{source}: unknown model {name!r}")
            params = {k: float(v) for k, v in f["params"].items()}
            bad = [k for k, v in params.items() if not np.isfinite(v)]
            if bad:
                raise InputError(f"{source}: fits.{name}.params.{bad[0]} is not a finite "
                                 "number: the fit cannot predict")
            fits[name] = MoistureFit(
                model=name, params=params,
                std_errors={k: float(v) for k, v in f["std_errors"].items()},
                covariance=np.asarray(f["covariance"], dtype=float), r_squared=float(f["r_squared"]),
                rmse=float(f["rmse"]), aic=float(f["aic"]), n=int(f["n"]), df_resid=int(f["df_resid"]),
                s2=float(f["s2"]), moisture_range=tuple(f["moisture_range"]), basis=str(f["basis"]))
        if not fits:
            raise InputError(f"{source}: the file holds no fitted model")
        if str(d["best"]) not in fits:
            raise InputError(f"{source}: best = {d['best']!r} is not one of its fits")
        return MoistureAnalysis(fits=fits, best=str(d["best"]), basis=str(d["basis"]), notes=list(d.get("notes", [])))
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{source}: malformed moisture fit ({exc})") from None


@dataclass
class AoRPrediction:
    """AoR predicted at one moisture content, with its interval."""

    moisture: float
    model: str
    aor_deg: float
    lower_deg: float
    upper_deg: float
    level: float
    extrapolated: bool

    def to_dict(self) -> dict:
        return {"moisture": self.moisture, "model": self.model, "aor_deg": self.aor_deg,
                "interval": [self.lower_deg, self.upper_deg], "level": self.level,
                "extrapolated": self.extrapolated}


def check_moisture(value, data) -> float:
    """Check a moisture content against the data a fit was made from; returns it as a float.

    ``value`` must be a finite fraction in [0, 1], and no further outside the data's moisture
    range ``[lo, hi]`` than the range's own span ``hi − lo`` (a farther value is almost always
    a percent given for a fraction, or the reverse). ``data`` is a :class:`MoistureFit`, a
    :class:`MoistureAnalysis` or a ``(lo, hi)`` pair. Raises :class:`InputError` naming the
    value, the range and the likely mix-up.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"moisture must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"moisture must be finite, got {x}")
    if isinstance(data, MoistureAnalysis):
        data = data.best_fit
    lo, hi = data.moisture_range if isinstance(data, MoistureFit) else map(float, data)
    if not 0 <= x <= 1:
        hint = f"; percent? {x:g} % is {x / 100:g}" if 1 < x <= 100 else ""
        raise InputError(f"moisture {x:g} is not a fraction in [0, 1]{hint}")
    span = hi - lo
    if x < lo - span or x > hi + span:
        raise InputError(
            f"moisture {x:g} is outside the data's range [{lo:g}, {hi:g}] by more than its span "
            f"{span:g}: check that it is given as a fraction like the data (not percent)")
    return x


def predict_aor(analysis: MoistureAnalysis | MoistureFit, moisture: float, *, model: str | None = None,
                level: float = 0.95) -> AoRPrediction:
    """Predict the AoR at ``moisture`` with a ``level`` prediction interval.

    ``model`` picks one of the fitted models; default the AIC choice. ``extrapolated`` is set
    when ``moisture`` is outside the fitted data's range; farther out than that range's span
    it is an error (:func:`check_moisture`).
    """
    if isinstance(analysis, MoistureFit):
        fit = analysis
    else:
        name = analysis.best if model in (None, "auto") else model
        if name not in analysis.fits:
            raise InputError(f"model {name!r} was not fitted (fitted: {', '.join(analysis.fits)})")
        fit = analysis.fits[name]
    x = check_moisture(moisture, fit)
    lo, hi = fit.interval(x, level)
    lo_r, hi_r = fit.moisture_range
    return AoRPrediction(moisture=x, model=fit.model, aor_deg=float(fit.predict(x)), lower_deg=float(lo[0]),
                         upper_deg=float(hi[0]), level=level, extrapolated=not lo_r <= x <= hi_r)


def plot_moisture_fit(analysis: MoistureAnalysis, cm, aor, path: str | Path, *, level: float = 0.95) -> Path:
    """Data, every fitted curve, and the chosen model's prediction band (PNG)."""
    from matplotlib.figure import Figure

    x, y = _check_xy(cm, aor)
    grid = np.linspace(x.min(), x.max(), 200)
    fig = Figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(x, y, "ko", ms=4, label="data")
    for name, fit in analysis.fits.items():
        ax.plot(grid, fit.predict(grid), lw=1.8 if name == analysis.best else 1.0,
                label=f"{fit.equation()} (R² {fit.r_squared:.3f}, AIC {fit.aic:.1f})")
    lo, hi = analysis.best_fit.interval(grid, level)
    ax.fill_between(grid, lo, hi, alpha=0.15, label=f"{level:.0%} prediction band ({analysis.best})")
    ax.set_xlabel(f"moisture content ({analysis.basis} basis)")
    ax.set_ylabel("angle of repose (°)")
    ax.legend(fontsize=7)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=120)
    return p
