"""Least-squares pieces shared by the estimators of full and half heaps.

R², the delta-method standard error of an angle, a straight-line fit and the choice
of a flank's points for a line fit: used by :mod:`demcal.aor.fit` (both flanks) and
:mod:`demcal.aor.half` (one flank).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["SQRT_HALF_PI", "EXP_M_HALF", "r_squared", "angle_and_se", "se_of", "line_lsq",
           "flank_window"]

SQRT_HALF_PI = math.sqrt(math.pi / 2.0)
EXP_M_HALF = math.exp(-0.5)


def r_squared(y: np.ndarray, yfit: np.ndarray) -> float:
    ss_res = float(np.sum((y - yfit) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan


def angle_and_se(S: float, dS: float) -> tuple[float, float]:
    """Angle (deg) of slope S and its standard error from that of S (delta method)."""
    return math.degrees(math.atan(abs(S))), math.degrees(abs(dS) / (1.0 + S * S))


def se_of(pcov: np.ndarray, grad: np.ndarray) -> float:
    v = float(grad @ pcov @ grad)
    return math.sqrt(v) if v >= 0 and math.isfinite(v) else math.nan


def line_lsq(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares line: (slope, intercept, R², rms residual)."""
    A = np.vstack([x, np.ones_like(x)]).T
    (m, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - (m * x + b)
    return float(m), float(b), r_squared(y, m * x + b), float(np.sqrt(np.mean(res**2)))


def flank_window(xf: np.ndarray, yf: np.ndarray, base: float, crest: float,
                  height_range: tuple[float, float] | None, tol: float):
    """Pick the points of one flank for the line fit; returns a boolean mask."""
    frac = (yf - base) / (crest - base)
    if height_range is not None:
        lo, hi = height_range
        return (frac >= lo) & (frac <= hi)
    # Automatic: the widest height window around mid-height whose line fit stays
    # within the tolerance (rms residual) — the straight part of the flank.
    best = (frac >= 0.3) & (frac <= 0.7)
    for width in np.arange(0.9, 0.39, -0.05):
        for centre in (0.5, 0.45, 0.55, 0.4, 0.6):
            lo, hi = centre - width / 2, centre + width / 2
            if lo < 0.02 or hi > 0.98:
                continue
            sel = (frac >= lo) & (frac <= hi)
            if np.count_nonzero(sel) < 5:
                continue
            *_, rms = line_lsq(xf[sel], yf[sel])
            if rms <= tol:
                return sel
    return best
