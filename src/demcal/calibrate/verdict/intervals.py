"""Credible intervals of the calibrated factors, the same way for every strategy.

The posterior of the factors x (a uniform prior over the factor box) given the targets
t_j (j = 1..m) is

    p(x | t) ∝ Π_j N(t_j; μ_j(x), σ_t,j² + σ_f,j(x)²),

with μ_j the surrogate's prediction of target j's response (the study's quadratic response
surface, or the Bayesian strategy's Gaussian process), σ_f,j(x) the surrogate's own standard
error there, and σ_t,j the target's uncertainty: the standard error of its mean, s_p/√m,
when it is the mean of m replicate photos with sd s_p; otherwise the scene's run-to-run
noise sd (a value measured once on the real material is as uncertain as one run of the
scene; the campaign's pooled noise, else the surrogate's residual sd).

For the response surface, σ_f² = s² · m(x)ᵀ (XᵀX)⁻¹ m(x) (the OLS standard error of the
fitted mean, s the residual sd, X the model matrix of the runs it was fitted on; Montgomery,
Design and Analysis of Experiments, §10.4); for the Gaussian process, its latent predictive
sd.

The posterior is sampled by a random-walk Metropolis sampler (Metropolis et al. 1953; many
chains side by side, each with a step adapted during burn-in towards an acceptance of
about 0.3), half the chains started at the best point and half at Sobol points of the box;
the kept draws give each factor's 90 % equal-tailed interval (5th and 95th percentiles).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

LEVEL = 0.90
CHAINS = 32
STEPS = 900
BURN = 300
THIN = 4
TARGET_ACCEPT = 0.3


def metropolis(logpost: Callable[[np.ndarray], np.ndarray], start: np.ndarray, d: int, *,
               seed: int = 0, chains: int = CHAINS, steps: int = STEPS, burn: int = BURN,
               thin: int = THIN) -> tuple[np.ndarray, float]:
    """Random-walk Metropolis in the unit box [0, 1]^d.

    ``logpost(U)`` takes points (k, d) of the unit box and returns their log densities (k,)
    (−inf where impossible). Half the chains start at ``start`` (jittered by 1 % of the box),
    half at Sobol points. Returns the kept draws ((steps − burn)/thin · chains, d) and the
    acceptance rate after burn-in.
    """
    from scipy.stats import qmc

    rng = np.random.default_rng([seed, 11])
    half = chains // 2
    try:
        sob = qmc.Sobol(d=d, rng=np.random.default_rng([seed, 12])).random(max(2, 2 ** math.ceil(math.log2(chains))))
    except TypeError:   # pragma: no cover - SciPy < 1.15
        sob = qmc.Sobol(d=d, seed=np.random.default_rng([seed, 12])).random(max(2, 2 ** math.ceil(math.log2(chains))))
    x = np.vstack([np.clip(np.asarray(start, float) + 0.01 * rng.standard_normal((half, d)), 0, 1),
                   sob[: chains - half]])
    lp = _safe(logpost, x)
    step = np.full(chains, 0.05)
    kept = []
    acc_n, acc_t = 0, 0
    window = np.zeros(chains)
    for i in range(steps):
        prop = x + step[:, None] * rng.standard_normal((chains, d))
        inside = np.all((prop >= 0) & (prop <= 1), axis=1)
        lq = np.full(chains, -np.inf)
        if inside.any():
            lq[inside] = _safe(logpost, prop[inside])
        accept = np.log(rng.random(chains)) < (lq - lp)
        accept &= np.isfinite(lq)
        x[accept] = prop[accept]
        lp[accept] = lq[accept]
        window += accept
        if i < burn and (i + 1) % 50 == 0:   # adapt each chain's step towards the target rate
            step *= np.exp(window / 50 - TARGET_ACCEPT)
            step = np.clip(step, 1e-4, 0.5)
            window[:] = 0
        if i >= burn:
            acc_n += int(accept.sum())
            acc_t += chains
            if (i - burn) % thin == 0:
                kept.append(x[np.isfinite(lp)].copy())
    draws = np.vstack(kept) if kept else np.empty((0, d))
    return draws, (acc_n / acc_t if acc_t else 0.0)


def _safe(logpost, U: np.ndarray) -> np.ndarray:
    with np.errstate(all="ignore"):
        v = np.asarray(logpost(U), dtype=float)
    return np.where(np.isfinite(v), v, -np.inf)


def gaussian_logpost(predict: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                     values: Sequence[float], target_sd: Sequence[float]) -> Callable[[np.ndarray], np.ndarray]:
    """log p(x | t) up to a constant, for ``predict(U) -> (mean (k, m), sd (k, m))``."""
    t = np.asarray(values, float)
    st2 = np.asarray(target_sd, float) ** 2

    def lp(U: np.ndarray) -> np.ndarray:
        mu, sd = predict(U)
        var = st2[None, :] + np.asarray(sd, float) ** 2
        return np.sum(-0.5 * (t[None, :] - mu) ** 2 / var - 0.5 * np.log(var), axis=1)

    return lp


def credible_intervals(draws_actual: np.ndarray, names: Sequence[str], lows: Sequence[float],
                       highs: Sequence[float], best: dict[str, float] | None = None,
                       level: float = LEVEL) -> dict[str, dict]:
    """Each factor's equal-tailed ``level`` interval of the draws (actual units)."""
    a = (1 - level) / 2
    out = {}
    for k, n in enumerate(names):
        col = draws_actual[:, k]
        lo, med, hi = (float(np.quantile(col, q)) for q in (a, 0.5, 1 - a))
        rec = {"low": lo, "median": med, "high": hi,
               "width_fraction_of_range": (hi - lo) / (highs[k] - lows[k])}
        if best is not None and n in best:
            rec["best"] = float(best[n])
        out[n] = rec
    return out


def joint_spread(draws_actual: np.ndarray, lows: Sequence[float], highs: Sequence[float], *,
                 cells: int = 10, mass: float = LEVEL) -> dict[str, float]:
    """How much of the factor box the joint posterior fills (what 1-D intervals hide: a
    band across the box projects onto every axis whole).

    With ``u = (x - low)/(high - low)`` the draws in range units:

    * ``box_volume_fraction``: the box cut into ``cells`` per factor (``cells**d`` cells),
      the fewest cells, fullest first, that hold ``mass`` of the draws, as a fraction of
      all cells (a histogram's highest-density region: 1/cells**d for draws all in one
      cell, ``mass`` for draws spread evenly once there are many per cell);
    * ``even_reference``: the same for as many draws spread evenly at random over the box
      (fixed seed): with few draws per cell the fullest cells are full by chance, so an
      even spread of 4 800 draws over 10³ cells reads 0.77, not 0.9; compare with it;
    * ``generalized_sd``: det(cov u)^(1/(2d)), the geometric mean of the principal sd's
      (1/sqrt(12) = 0.289 for draws spread evenly over the box).
    """
    X = np.asarray(draws_actual, float)
    lo, hi = np.asarray(lows, float), np.asarray(highs, float)
    if X.ndim != 2 or len(X) < 2 or X.shape[1] != lo.size:
        return {"box_volume_fraction": float("nan"), "even_reference": float("nan"),
                "generalized_sd": float("nan"), "cells_per_factor": cells, "mass": mass}
    U = (X - lo) / (hi - lo)
    d = U.shape[1]
    cov = np.atleast_2d(np.cov(U, rowvar=False))
    det = float(np.linalg.det(cov))
    even = np.random.default_rng(0).random(U.shape)
    return {"box_volume_fraction": _hdr_fraction(U, cells, mass),
            "even_reference": _hdr_fraction(even, cells, mass),
            "generalized_sd": det ** (1.0 / (2 * d)) if det > 0 else 0.0,
            "cells_per_factor": cells, "mass": mass}


def _hdr_fraction(U: np.ndarray, cells: int, mass: float) -> float:
    """The fewest of the ``cells**d`` cells, fullest first, holding ``mass`` of the draws
    ``U`` (range units), as a fraction of all cells."""
    d = U.shape[1]
    idx = np.clip(np.floor(U * cells).astype(np.int64), 0, cells - 1)
    flat = np.ravel_multi_index(idx.T, (cells,) * d)
    counts = np.sort(np.bincount(flat, minlength=cells ** d))[::-1]
    need = int(np.searchsorted(np.cumsum(counts), mass * len(U) - 1e-9) + 1)
    return need / cells ** d


def rsm_predictor(results: Sequence, fit_data: Sequence) -> Callable:
    """``predict(X actual (k, d)) -> (mean (k, m), sd (k, m))`` of response surfaces
    (:class:`demcal.doe.analysis.ResponseSurfaceResult`, each with the table it was fitted
    on), the sd being the OLS standard error of the fitted mean, s·√(m(x)ᵀ(XᵀX)⁻¹m(x))."""
    from demcal.doe.model import model_matrix, parse_term

    parts = []
    for r, data in zip(results, fit_data):
        model = r.model
        exps = [parse_term(t, model.factor_names) for t in model.terms]
        Xc = model._as_coded(data[list(model.factor_names)].to_numpy(float))
        M = model_matrix(Xc, exps)
        inv = np.linalg.pinv(M.T @ M)
        b = np.array([model.coded_coefficients[t] for t in ["Intercept", *model.terms]], dtype=float)
        parts.append((model, exps, inv, float(r.s), b))

    def predict(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mus, sds = [], []
        for model, exps, inv, s, b in parts:
            m = model_matrix(model._as_coded(X), exps)
            mus.append(m @ b)
            h = np.einsum("ij,jk,ik->i", m, inv, m)
            sds.append(np.sqrt(np.maximum(h, 0.0)) * s)
        return np.column_stack(mus), np.column_stack(sds)

    return predict


def interval_record(names, lows, highs, draws_actual, acceptance, method: str, likelihood: str,
                    best: dict | None, held: dict | None = None) -> dict:
    """``calibration.json`` → ``intervals``."""
    return {"level": LEVEL, "method": method, "likelihood": likelihood,
            "samples": int(len(draws_actual)), "acceptance": float(acceptance),
            "factors": credible_intervals(draws_actual, names, lows, highs, best) if len(draws_actual) else {},
            "joint": joint_spread(draws_actual, lows, highs),
            "held": dict(held or {})}
