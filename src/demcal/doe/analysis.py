"""Analysis of designed experiments: screening effects and quadratic response surfaces.

Both fits are ordinary least squares (statsmodels) in coded units; see
:mod:`demcal.doe.model` for the actual-unit form. Sums of squares of terms and groups of
terms are *adjusted* (type III: the increase of the residual sum of squares when the term or
group is dropped from the full model), as Minitab's "Adj SS".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import stats

from demcal.doe.factors import DUMMY_PREFIX, META_COLUMNS, Factor, check_factors
from demcal.doe.model import (INTERCEPT, Exponents, ResponseModel, model_matrix,
                              parse_term, quadratic_terms, term_kind, term_name)
from demcal.errors import InputError
from demcal.jsonio import to_jsonable

CURVATURE = "Ct Pt"


# ---------------------------------------------------------------- input checks


def _numeric_column(df: pd.DataFrame, col: str) -> np.ndarray:
    s = df[col]
    if pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s):
        v = s.to_numpy(float)
    else:
        conv = pd.to_numeric(s, errors="coerce")
        bad = conv.isna() & s.notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(f"column {col!r}: non-numeric cell {s.iloc[i]!r} in data row {i + 1}")
        v = conv.to_numpy(float)
    if np.isnan(v).any():
        rows = ", ".join(str(i + 1) for i in np.flatnonzero(np.isnan(v))[:5])
        raise InputError(f"column {col!r}: empty cell(s) in data row(s) {rows}")
    if not np.isfinite(v).all():
        raise InputError(f"column {col!r}: infinite value")
    big = np.abs(v) > MAX_MAGNITUDE
    if big.any():   # sums of squares would overflow to inf: every statistic would be NaN
        i = int(np.flatnonzero(big)[0])
        raise InputError(f"column {col!r}: value {v[i]:.3g} in data row {i + 1} is too large "
                         f"to analyse (|x| > {MAX_MAGNITUDE:.0e})")
    return v


#: Largest magnitude a data cell may have: its square, summed over thousands of rows, must
#: stay finite in float64 (max ≈ 1.8e308).
MAX_MAGNITUDE = 1e150


def infer_factor_names(df: pd.DataFrame, response: str) -> list[str]:
    """Factor columns of a design/results table: every column but the response, the
    bookkeeping columns and ``dummy_*``; each must look like a design factor (2 to 5 levels)."""
    names = [c for c in df.columns
             if c != response and c not in META_COLUMNS and not str(c).startswith(DUMMY_PREFIX)]
    for c in names:
        n_levels = df[c].nunique()
        if n_levels > 5:
            raise InputError(
                f"column {c!r} has {n_levels} distinct values and does not look like a design "
                "factor; name the factors explicitly (--factors)")
    if not names:
        raise InputError("no factor columns found")
    return names


def prepare(df: pd.DataFrame, response: str, factors: Sequence[Factor | str] | None = None
            ) -> tuple[list[Factor], np.ndarray, np.ndarray]:
    """Check a results table and return ``(factors, x_actual (n, k), y (n,))``.

    ``factors`` may be :class:`Factor` objects (their box is used for coding) or column names
    (the box is taken from the data's lowest and highest levels); default: inferred columns.
    """
    if not isinstance(df, pd.DataFrame):
        raise InputError("results must be a table (DataFrame)")
    if response not in df.columns:
        raise InputError(f"response column {response!r} not in the table (columns: {', '.join(map(str, df.columns))})")
    if factors is None:
        factors = infer_factor_names(df, response)
    names = [f.name if isinstance(f, Factor) else str(f) for f in factors]
    missing = [n for n in names if n not in df.columns]
    if missing:
        raise InputError(f"results table is missing factor column(s): {', '.join(missing)}")
    if response in names:
        raise InputError(f"{response!r} is both the response and a factor")
    x = np.column_stack([_numeric_column(df, n) for n in names])
    y = _numeric_column(df, response)
    out: list[Factor] = []
    for j, f in enumerate(factors):
        lo, hi = float(x[:, j].min()), float(x[:, j].max())
        if lo == hi:
            raise InputError(f"factor {names[j]!r} is constant ({lo:g}) in the results: it has no effect to estimate")
        out.append(f if isinstance(f, Factor) else Factor(name=names[j], low=lo, high=hi))
    return check_factors(out), x, y


def _coded(x: np.ndarray, factors: Sequence[Factor]) -> np.ndarray:
    return np.column_stack([f.to_coded(x[:, j]) for j, f in enumerate(factors)])


def _check_estimable(X: np.ndarray, names: Sequence[str], what: str) -> None:
    n, p = X.shape
    if n < p:
        raise InputError(f"{n} runs are fewer than the {p} terms of the {what} (intercept included)")
    rank = np.linalg.matrix_rank(X)
    if rank < p:
        # name a term that depends on the others
        for j in range(1, p):
            if np.linalg.matrix_rank(X[:, : j + 1]) < j + 1:
                raise InputError(f"the design cannot estimate the {what}: term {names[j]!r} is aliased "
                                 "with earlier terms")
        raise InputError(f"the design cannot estimate the {what} (rank {rank} < {p} terms)")


def _adjusted_ss(X: np.ndarray, y: np.ndarray, cols: Sequence[int], rss_full: float) -> float:
    keep = [j for j in range(X.shape[1]) if j not in set(cols)]
    beta, *_ = np.linalg.lstsq(X[:, keep], y, rcond=None)
    r = y - X[:, keep] @ beta
    return float(r @ r - rss_full)


def _pure_error(c: np.ndarray, y: np.ndarray) -> tuple[float, int, int]:
    """Pure-error SS and df from replicated points; also the number of distinct points."""
    keys = [tuple(np.round(row, 9)) for row in c]
    groups: dict[tuple, list[float]] = {}
    for key, v in zip(keys, y):
        groups.setdefault(key, []).append(v)
    ss = sum(float(((np.asarray(g) - np.mean(g)) ** 2).sum()) for g in groups.values())
    df = sum(len(g) - 1 for g in groups.values())
    return ss, df, len(groups)


# ---------------------------------------------------------------- screening


@dataclass
class ScreeningResult:
    """Main-effects analysis of a two-level screening design (e.g. Plackett-Burman).

    Effects are ``mean(y | +1) − mean(y | −1)`` = twice the coded coefficient; their standard
    error is from the residual mean square (``method="ols"``) or, when no error degrees of
    freedom are left, Lenth's pseudo standard error (``method="lenth"``).
    """

    response: str
    factors: list[Factor]
    effects: dict[str, float]
    coefficients: dict[str, float]        # coded, with Intercept
    std_errors: dict[str, float]          # of the coefficients
    t_values: dict[str, float]            # standardized effects (factors only)
    p_values: dict[str, float]            # factors only; the curvature's is curvature_p
    contributions: dict[str, float]       # % of the total sum of squares
    ranking: list[str]                    # factors by |t|, largest first
    significant: list[str]                # ranked, p < alpha
    alpha: float
    method: str                           # "ols" or "lenth"
    df_error: float
    critical_t: float                     # |t| above which an effect is significant
    pse: float | None = None
    curvature_p: float | None = None
    r_squared: float | None = None
    n_runs: int = 0
    model: ResponseModel | None = None
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "response": self.response,
            "effects": to_jsonable(self.effects),
            "coefficients": to_jsonable(self.coefficients),
            "std_errors": to_jsonable(self.std_errors),
            "t_values": to_jsonable(self.t_values),
            "p_values": to_jsonable(self.p_values),
            "contributions_percent": to_jsonable(self.contributions),
            "ranking": self.ranking,
            "significant": self.significant,
            "alpha": self.alpha,
            "method": self.method,
            "df_error": to_jsonable(self.df_error),
            "critical_t": to_jsonable(self.critical_t),
            "pse": to_jsonable(self.pse),
            "curvature_p": to_jsonable(self.curvature_p),
            "r_squared": to_jsonable(self.r_squared),
            "n_runs": self.n_runs,
            "notes": self.notes,
        }


def lenth_pse(effects: np.ndarray) -> float:
    """Lenth's pseudo standard error of effects (Lenth 1989, Technometrics 31, 469-473).

    ``s0 = 1.5 median|c|``; ``PSE = 1.5 median{|c| : |c| < 2.5 s0}``. Inference uses a
    t distribution with ``m/3`` degrees of freedom, ``m`` = number of effects.
    """
    a = np.abs(np.asarray(effects, dtype=float))
    s0 = 1.5 * np.median(a)
    trimmed = a[a < 2.5 * s0]
    return float(1.5 * np.median(trimmed)) if trimmed.size else float("nan")


def analyze_screening(df: pd.DataFrame, response: str, factors: Sequence[Factor | str] | None = None,
                      *, alpha: float = 0.05, method: str = "auto") -> ScreeningResult:
    """Main effects, coefficients, standard errors, t, p and contribution of each factor.

    Parameters
    ----------
    df : DataFrame
        Results: factor columns (actual units) and the response column.
    response : str
        Response column.
    factors : sequence of Factor or str, optional
        Factors to analyse (default: inferred, see :func:`infer_factor_names`).
    alpha : float
        Significance level for ``significant``.
    method : {"auto", "ols", "lenth"}
        ``auto`` uses the residual mean square when error degrees of freedom are left, else
        Lenth's pseudo standard error (with the ``dummy_*`` columns' contrasts, if any).

    Notes
    -----
    Centre points (all factors at coded 0, alongside two-level runs) add a curvature term
    ``Ct Pt`` to the model, as Minitab does; its p value is ``curvature_p``.
    """
    if method not in ("auto", "ols", "lenth"):
        raise InputError(f"method must be auto, ols or lenth, got {method!r}")
    if not 0 < alpha < 1:
        raise InputError("alpha must lie between 0 and 1")
    factors, x, y = prepare(df, response, factors)
    c = _coded(x, factors)
    names = [f.name for f in factors]
    n, k = c.shape
    is_centre = np.all(np.abs(c) < 1e-9, axis=1)
    cols = [np.ones(n), *c.T]
    col_names = [INTERCEPT, *names]
    has_curv = bool(is_centre.any() and (~is_centre).any())
    if has_curv:
        cols.append(is_centre.astype(float))
        col_names.append(CURVATURE)
    X = np.column_stack(cols)
    _check_estimable(X, col_names, "main-effects model")
    ols = sm.OLS(y, X).fit()
    b = ols.params
    df_err = float(ols.df_resid)
    notes: list[str] = []
    if method == "auto":
        method = "ols" if df_err > 0 else "lenth"
    coef = dict(zip(col_names, b))
    effects = {nm: 2.0 * coef[nm] for nm in names}
    rss = float(ols.ssr)
    sst = float(((y - y.mean()) ** 2).sum())
    contrib = {nm: 100.0 * _adjusted_ss(X, y, [j + 1], rss) / sst if sst > 0 else float("nan")
               for j, nm in enumerate(names)}
    pse = None
    curv_p = None
    if method == "ols":
        if df_err <= 0:
            raise InputError("no error degrees of freedom are left for an OLS test: use Lenth's method")
        se = dict(zip(col_names, ols.bse))
        t = {nm: coef[nm] / se[nm] if se[nm] > 0 else math.copysign(math.inf, coef[nm]) for nm in col_names}
        p = {nm: float(2 * stats.t.sf(abs(t[nm]), df_err)) for nm in col_names}
        if rss <= 1e-24 * max(sst, 1.0):
            notes.append("residuals are zero: the response is exactly linear in the factors")
        crit = float(stats.t.ppf(1 - alpha / 2, df_err))
        if has_curv:
            curv_p = p[CURVATURE]
    else:
        contrasts = list(effects.values())
        dummy_cols = [col for col in df.columns if str(col).startswith(DUMMY_PREFIX)]
        for col in dummy_cols:
            d = _numeric_column(df, col)
            plus, minus = d > 0, d < 0
            if plus.any() and minus.any():
                contrasts.append(float(y[plus].mean() - y[minus].mean()))
        m = len(contrasts)
        pse = lenth_pse(np.array(contrasts))
        df_err = m / 3.0
        if not pse > 0:
            raise InputError("Lenth's pseudo standard error is zero (all effects equal or zero): "
                             "no test is possible")
        se = {nm: pse / 2.0 for nm in names}  # PSE is on the effect scale; coef = effect / 2
        t = {nm: effects[nm] / pse for nm in names}
        p = {nm: float(2 * stats.t.sf(abs(t[nm]), df_err)) for nm in names}
        crit = float(stats.t.ppf(1 - alpha / 2, df_err))
        notes.append(f"no error degrees of freedom: Lenth's pseudo standard error ({m} effects, "
                     f"t with {df_err:g} df)")
    ranking = sorted(names, key=lambda nm: -abs(t[nm]))
    significant = [nm for nm in ranking if p[nm] < alpha]
    model = ResponseModel(response=response, factors=factors, terms=names,
                          coded_coefficients={INTERCEPT: coef[INTERCEPT], **{nm: coef[nm] for nm in names}},
                          statistics={"kind": "main_effects", "r_squared": float(ols.rsquared)})
    return ScreeningResult(
        response=response, factors=factors, effects=effects,
        coefficients={nm: coef[nm] for nm in col_names},
        std_errors={nm: se[nm] for nm in se}, t_values={nm: t[nm] for nm in names},
        p_values={nm: p[nm] for nm in names}, contributions=contrib, ranking=ranking,
        significant=significant, alpha=alpha, method=method, df_error=df_err, critical_t=crit,
        pse=pse, curvature_p=curv_p, r_squared=float(ols.rsquared), n_runs=n, model=model, notes=notes)


# ---------------------------------------------------------------- response surface


@dataclass
class ResponseSurfaceResult:
    """A quadratic (or reduced) response surface with its ANOVA.

    ``anova`` columns: ``source, kind, df, ss, ms, f, p`` (adjusted sums of squares;
    ``kind`` is model, group, term, error or total); rows
    ``Model, Linear, <linear terms>, Square, <squares>, 2-Way Interaction, <interactions>,
    Error, Lack-of-Fit, Pure Error, Total``. ``coded_table``: ``term, coef, se, t, p, vif``.
    """

    model: ResponseModel
    anova: pd.DataFrame
    coded_table: pd.DataFrame
    r_squared: float
    adj_r_squared: float
    pred_r_squared: float | None
    cv_percent: float
    s: float                              # root mean square error
    lack_of_fit_p: float | None
    lack_of_fit_note: str
    removed_terms: list[str]
    fitted: np.ndarray
    residuals: np.ndarray
    n_runs: int
    notes: list[str] = field(default_factory=list)

    @property
    def coefficients(self) -> dict[str, float]:
        return self.model.coefficients

    def to_dict(self) -> dict:
        anova = [{k: (to_jsonable(v) if k not in ("source", "kind") else v) for k, v in row.items()}
                 for row in self.anova.to_dict(orient="records")]
        for row in anova:
            if row["df"] is not None:
                row["df"] = int(row["df"])
        return {
            "response": self.model.response,
            "factors": [f.to_dict() for f in self.model.factors],
            "terms": self.model.terms,
            "coefficients": to_jsonable(self.model.coefficients),
            "coded_coefficients": to_jsonable(self.model.coded_coefficients),
            "coded_table": [{k: (to_jsonable(v) if k != "term" else v) for k, v in row.items()}
                            for row in self.coded_table.to_dict(orient="records")],
            "r_squared": to_jsonable(self.r_squared),
            "adj_r_squared": to_jsonable(self.adj_r_squared),
            "pred_r_squared": to_jsonable(self.pred_r_squared),
            "cv_percent": to_jsonable(self.cv_percent),
            "s": to_jsonable(self.s),
            "lack_of_fit_p": to_jsonable(self.lack_of_fit_p),
            "lack_of_fit_note": self.lack_of_fit_note,
            "anova": anova,
            "removed_terms": self.removed_terms,
            "n_runs": self.n_runs,
            "equation": self.model.equation(),
            "notes": self.notes,
        }


def _is_hierarchy_safe(e: Exponents, terms: Sequence[Exponents]) -> bool:
    """True when no other term in ``terms`` contains ``e`` (so it can be dropped)."""
    for o in terms:
        if o != e and all(oi >= ei for oi, ei in zip(o, e)):
            return False
    return True


def _fit_terms(c: np.ndarray, y: np.ndarray, terms: list[Exponents], names: list[str]):
    X = model_matrix(c, terms)
    term_names = [INTERCEPT] + [term_name(e, names) for e in terms]
    _check_estimable(X, term_names, "model")
    if X.shape[0] == X.shape[1]:
        raise InputError(f"{X.shape[0]} runs for {X.shape[1]} terms leave no degrees of freedom for error: "
                         "add runs (centre points) or drop terms")
    return X, term_names, sm.OLS(y, X).fit()


def fit_response_surface(df: pd.DataFrame, response: str, factors: Sequence[Factor | str] | None = None,
                         *, terms: Sequence[str] | None = None, reduce: bool = False,
                         alpha_remove: float = 0.1) -> ResponseSurfaceResult:
    """Fit a full quadratic response surface by OLS and build its ANOVA.

    Model (coded units ``c``): ``y = b0 + Σ b_i c_i + Σ b_ii c_i² + Σ_{i<j} b_ij c_i c_j``
    (Montgomery, §11.4); also returned in actual units.

    Parameters
    ----------
    df, response, factors
        As in :func:`analyze_screening`. With factor *names*, the box is the data's range.
    terms : sequence of str, optional
        Use these terms instead of the full quadratic (names as ``A``, ``A^2``, ``A*B``).
    reduce : bool
        Backward elimination: repeatedly drop the least significant term with
        ``p > alpha_remove`` whose removal keeps the model hierarchical.
    alpha_remove : float
        Threshold of the backward elimination (Minitab's default 0.1).

    Notes
    -----
    Lack of fit compares the residual with pure error from replicated points:
    ``F = (SS_LOF/df_LOF) / (SS_PE/df_PE)``. It is reported as not estimable (``None``) when
    there are no replicates, when every distinct point is used up by the model, or when pure
    error is zero (deterministic replicates run with the same seed).
    ``pred_r_squared = 1 − PRESS/SS_total``, ``PRESS = Σ (e_i / (1 − h_ii))²``.
    """
    factors, x, y = prepare(df, response, factors)
    names = [f.name for f in factors]
    c = _coded(x, factors)
    n, k = c.shape
    if terms is None:
        exps = quadratic_terms(k)
    else:
        exps = [parse_term(t, names) for t in terms]
        if any(sum(e) == 0 for e in exps):
            raise InputError("the intercept is always in the model; do not list it as a term")
    removed: list[str] = []
    X, term_names, ols = _fit_terms(c, y, exps, names)
    if reduce:
        while True:
            p = ols.pvalues[1:]
            cand = [(p[j], j) for j, e in enumerate(exps) if _is_hierarchy_safe(e, exps) and p[j] > alpha_remove]
            if not cand or len(exps) == 1:
                break
            _, j = max(cand)
            removed.append(term_name(exps[j], names))
            exps = exps[:j] + exps[j + 1:]
            X, term_names, ols = _fit_terms(c, y, exps, names)

    b = ols.params
    rss = float(ols.ssr)
    df_e = int(round(ols.df_resid))
    mse = rss / df_e
    sst = float(((y - y.mean()) ** 2).sum())
    if sst <= 0:
        raise InputError(f"response {response!r} is constant: nothing to model")
    p_tot = X.shape[1]

    def row(source, df_, ss, kind):
        ms = ss / df_ if df_ > 0 else float("nan")
        f = ms / mse if mse > 0 else (float("inf") if ss > 0 else float("nan"))
        pv = float(stats.f.sf(f, df_, df_e)) if mse > 0 else (0.0 if ss > 0 else float("nan"))
        return {"source": source, "kind": kind, "df": df_, "ss": ss, "ms": ms, "f": f, "p": pv}

    nan = float("nan")
    rows = [row("Model", p_tot - 1, sst - rss, "model")]
    kinds = {"linear": "Linear", "square": "Square", "interaction": "2-Way Interaction", "other": "Other"}
    for kind, label in kinds.items():
        idx = [j + 1 for j, e in enumerate(exps) if term_kind(e) == kind]
        if not idx:
            continue
        rows.append(row(label, len(idx), _adjusted_ss(X, y, idx, rss), "group"))
        for j in idx:
            rows.append(row(term_names[j], 1, _adjusted_ss(X, y, [j], rss), "term"))
    rows.append({"source": "Error", "kind": "error", "df": df_e, "ss": rss, "ms": mse, "f": nan, "p": nan})
    ss_pe, df_pe, n_distinct = _pure_error(c, y)
    df_lof = df_e - df_pe
    ss_lof = rss - ss_pe
    lof_p: float | None = None
    if df_pe == 0:
        note = "lack of fit not estimable: no replicated points (no pure error)"
    elif df_lof <= 0:
        note = "lack of fit not estimable: the model uses up every distinct design point"
    elif ss_pe <= 1e-12 * sst:
        note = ("lack of fit not estimable: pure error is zero (replicates are identical; give "
                "replicated DEM runs distinct packing seeds)")
    else:
        f_lof = (ss_lof / df_lof) / (ss_pe / df_pe)
        lof_p = float(stats.f.sf(f_lof, df_lof, df_pe))
        note = f"lack of fit F = {f_lof:.4g} on ({df_lof}, {df_pe}) df"
    if df_pe > 0 and df_lof > 0:
        ms_lof, ms_pe = ss_lof / df_lof, ss_pe / df_pe
        f_lof = ms_lof / ms_pe if lof_p is not None else float("nan")
        rows.append({"source": "Lack-of-Fit", "kind": "error", "df": df_lof, "ss": ss_lof, "ms": ms_lof,
                     "f": f_lof, "p": nan if lof_p is None else lof_p})
        rows.append({"source": "Pure Error", "kind": "error", "df": df_pe, "ss": ss_pe, "ms": ms_pe,
                     "f": nan, "p": nan})
    rows.append({"source": "Total", "kind": "total", "df": n - 1, "ss": sst, "ms": nan, "f": nan, "p": nan})
    anova = pd.DataFrame(rows, columns=["source", "kind", "df", "ss", "ms", "f", "p"])

    # PRESS from the hat matrix
    h = np.einsum("ij,ij->i", X @ np.linalg.pinv(X.T @ X), X)
    resid = y - X @ b
    notes: list[str] = []
    if np.any(h > 1 - 1e-10):
        pred_r2 = None
        notes.append("predicted R² not estimable: a run has leverage 1 (the model passes through it)")
    else:
        press = float(((resid / (1 - h)) ** 2).sum())
        pred_r2 = 1 - press / sst
    r2 = 1 - rss / sst
    adj = 1 - (rss / df_e) / (sst / (n - 1))
    s = math.sqrt(mse)
    cv = 100 * s / abs(float(y.mean())) if y.mean() != 0 else float("nan")

    # coded coefficient table with VIFs
    se = ols.bse
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(se > 0, b / se, np.sign(b) * np.inf)
        pv = 2 * stats.t.sf(np.abs(t), df_e)
    vif = [float("nan")]
    for j in range(1, p_tot):
        others = [i for i in range(p_tot) if i != j]
        beta, *_ = np.linalg.lstsq(X[:, others], X[:, j], rcond=None)
        r = X[:, j] - X[:, others] @ beta
        ssj = float(((X[:, j] - X[:, j].mean()) ** 2).sum())
        vif.append(ssj / float(r @ r) if r @ r > 0 else float("inf"))
    table = pd.DataFrame({"term": term_names, "coef": b, "se": se, "t": t, "p": pv, "vif": vif})

    model = ResponseModel(response=response, factors=factors, terms=term_names[1:],
                          coded_coefficients=dict(zip(term_names, map(float, b))),
                          statistics={"kind": "response_surface", "r_squared": r2, "adj_r_squared": adj,
                                      "pred_r_squared": pred_r2, "s": s, "n_runs": n})
    if r2 > 1 - 1e-12 and sst > 0:
        notes.append("the model fits the data exactly (residuals are zero)")
    return ResponseSurfaceResult(
        model=model, anova=anova, coded_table=table, r_squared=r2, adj_r_squared=adj,
        pred_r_squared=pred_r2, cv_percent=cv, s=s, lack_of_fit_p=lof_p, lack_of_fit_note=note,
        removed_terms=removed, fitted=X @ b, residuals=resid, n_runs=n, notes=notes)


__all__ = ["ScreeningResult", "ResponseSurfaceResult", "analyze_screening", "fit_response_surface",
           "lenth_pse", "prepare", "infer_factor_names"]
