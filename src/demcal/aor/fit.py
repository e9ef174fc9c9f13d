"""Angle of repose of a full heap (both flanks) from its profile (upper contour, mm).

Three estimators, all taking a :class:`~demcal.aor.profile.Profile` so that photographs
(:mod:`demcal.aor.image`) and simulated heaps (:mod:`demcal.aor.render`) are
measured by the same code:

- :func:`gaussian_aor` — the Gaussian inflection method of Luo et al. (2018):
  fit ``y = y0 + A/(w*sqrt(pi/2)) * exp(-2 (x - xc)^2 / w^2)``; the inflection
  points are at ``x = xc ± w/2`` where the slope is
  ``|S| = 2 A exp(-1/2) / (w^2 sqrt(pi/2))`` and the angle is ``arctan |S|``.
- :func:`height_diameter_aor` — ``arctan(2 H / D)``.
- :func:`line_fit_aor` — a least-squares line through the straight part of each flank.

The one-flank estimators of half heaps live in :mod:`demcal.aor.half` and the profile
type in :mod:`demcal.aor.profile`; both are importable from here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import curve_fit

from demcal.aor.half import (FLANK_SIDES, HalfGaussianAoR, flank_points, half_gaussian_aor,
                             height_run_aor, line_fit_flank)
from demcal.aor.lsq import (EXP_M_HALF, SQRT_HALF_PI, angle_and_se, flank_window, line_lsq,
                            r_squared, se_of)
from demcal.aor.profile import MIN_POINTS, Profile, check_profile
from demcal.errors import InputError

__all__ = [
    "Profile",
    "GaussianAoR",
    "LineAoR",
    "gaussian",
    "split_gaussian",
    "gaussian_aor",
    "height_diameter_aor",
    "line_fit_aor",
    "MIN_POINTS",
    "FLANK_SIDES",
    "HalfGaussianAoR",
    "half_gaussian_aor",
    "height_run_aor",
    "line_fit_flank",
    "flank_points",
]


@dataclass(frozen=True)
class GaussianAoR:
    """Result of the Gaussian inflection method.

    ``angle_deg`` is the mean of the flanks. Fit parameters are in mm (``A`` in
    mm²: the area under the Gaussian). With ``per_flank`` fits, ``A`` and ``w``
    are the means of the flanks' values and ``A_left`` … ``w_right`` hold each.
    ``stderr`` holds the standard errors of ``y0``, ``A``, ``xc``, ``w`` (and of
    the angles, in degrees, as ``left_deg``, ``right_deg``, ``angle_deg``).
    """

    angle_deg: float
    left_deg: float
    right_deg: float
    r_squared: float
    y0: float
    A: float
    xc: float
    w: float
    stderr: dict[str, float]
    per_flank: bool = False
    A_left: float = math.nan
    A_right: float = math.nan
    w_left: float = math.nan
    w_right: float = math.nan
    n_points: int = 0

    @property
    def inflection_mm(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((x, y) left, (x, y) right) inflection points in mm."""
        wl = self.w_left if self.per_flank else self.w
        wr = self.w_right if self.per_flank else self.w
        xl, xr = self.xc - wl / 2.0, self.xc + wr / 2.0
        return (xl, float(self.evaluate(xl))), (xr, float(self.evaluate(xr)))

    @property
    def slopes(self) -> tuple[float, float]:
        """(left, right) slopes dy/dx at the inflection points (left > 0, right < 0)."""
        return math.tan(math.radians(self.left_deg)), -math.tan(math.radians(self.right_deg))

    def evaluate(self, x) -> np.ndarray:
        """The fitted curve at ``x`` (mm)."""
        x = np.asarray(x, dtype=float)
        if self.per_flank:
            return split_gaussian(x, self.y0, self.peak_height, self.xc, self.w_left, self.w_right)
        return gaussian(x, self.y0, self.A, self.xc, self.w)

    @property
    def peak_height(self) -> float:
        """Height of the fitted crest above ``y0`` (mm): ``A / (w sqrt(pi/2))``."""
        if self.per_flank:
            return self.A_left / (self.w_left * SQRT_HALF_PI)
        return self.A / (self.w * SQRT_HALF_PI)


@dataclass(frozen=True)
class LineAoR:
    """Straight-segment line fit of each flank; segments are (x_start, x_end) in mm."""

    angle_deg: float
    left_deg: float
    right_deg: float
    left_segment_mm: tuple[float, float]
    right_segment_mm: tuple[float, float]
    left_r_squared: float
    right_r_squared: float
    left_line: tuple[float, float] = field(default=(math.nan, math.nan))   # (slope, intercept)
    right_line: tuple[float, float] = field(default=(math.nan, math.nan))


def gaussian(x, y0: float, A: float, xc: float, w: float):
    """The study's peak function ``y0 + A/(w sqrt(pi/2)) exp(-2 (x-xc)^2 / w^2)``."""
    return y0 + A / (w * SQRT_HALF_PI) * np.exp(-2.0 * (x - xc) ** 2 / (w * w))


def split_gaussian(x, y0: float, H: float, xc: float, wl: float, wr: float):
    """Two half-Gaussians of widths ``wl`` (x < xc) and ``wr`` joined at the crest ``y0 + H``."""
    x = np.asarray(x, dtype=float)
    w = np.where(x < xc, wl, wr)
    return y0 + H * np.exp(-2.0 * (x - xc) ** 2 / (w * w))


def _check_fittable(profile: Profile, both_flanks: bool = True) -> tuple[np.ndarray, np.ndarray]:
    x, y = check_profile(profile).x_mm, profile.y_mm
    if x.size < MIN_POINTS:
        raise InputError(f"profile too short to fit: {x.size} points (need at least {MIN_POINTS})")
    span = float(x[-1] - x[0])
    rise = float(y.max() - y.min())
    # A heap must rise well above its own pixel scale: flatter than 1% of its width is no heap.
    if rise <= 0.01 * span:
        raise InputError(
            f"profile is flat: it rises {rise:.3g} mm over {span:.3g} mm (no heap to fit)"
        )
    if not both_flanks:
        return x, y
    # Both flanks must be present: enough points below half height on each side of the crest.
    half = y.min() + 0.5 * rise
    k = int(np.argmax(y))
    if np.count_nonzero(y[:k] < half) < 2 or np.count_nonzero(y[k + 1:] < half) < 2:
        raise InputError("profile does not show both flanks of a heap (the crest is at an end)")
    return x, y


def _moment_guess(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """Initial (y0, A, xc, w) from the profile's moments (σ = w/2 for this peak form)."""
    y0 = float(y.min())
    wts = np.clip(y - y0, 0.0, None)
    area = float(np.sum(0.5 * (wts[1:] + wts[:-1]) * np.diff(x)))   # trapezoid rule
    xc = float(np.sum(wts * x) / np.sum(wts))
    var = float(np.sum(wts * (x - xc) ** 2) / np.sum(wts))
    w = 2.0 * math.sqrt(max(var, 1e-12))
    # The moments of a heap that is a cone, not a Gaussian, still give a usable start;
    # rescale A so that the start matches the crest height.
    A = (float(y.max()) - y0) * w * SQRT_HALF_PI
    return y0, max(A, area * 1e-3), xc, w


def gaussian_aor(profile: Profile, per_flank: bool = False, *,
                 inside_only: bool = True) -> GaussianAoR:
    """Angle of repose by the Gaussian inflection method (Luo et al. 2018).

    Fits ``y = y0 + A/(w sqrt(pi/2)) exp(-2 (x - xc)^2 / w^2)`` by nonlinear least
    squares (bounded trust-region, started from the profile's moments). The
    inflection points are ``x = xc ± w/2``; the slope there is
    ``|S| = 2 A exp(-1/2) / (w^2 sqrt(pi/2))`` and the AoR is ``arctan |S|``.
    A single symmetric fit gives equal left and right angles.

    With ``per_flank=True`` each flank gets its own width (a split Gaussian
    ``y0 + H exp(-2 (x - xc)^2 / w_side^2)`` with a common crest ``(xc, y0 + H)``),
    so the left and right angles, ``arctan(2 H exp(-1/2) / w_side)``, can differ.

    Raises :class:`InputError` when the profile is too short, flat, shows no
    crest between two flanks, or the fit does not converge, and (``inside_only``, the
    default) when the fit puts an inflection point outside the profile: the angle would
    then be read off the model where there is no data. ``inside_only=False`` returns such
    a fit, for a caller that diagnoses why a heap is not Gaussian-shaped
    (:func:`demcal.scenes.repose.measure_heap`).
    """
    x, y = _check_fittable(profile)
    span = float(x[-1] - x[0])
    rise = float(y.max() - y.min())
    dx = float(np.median(np.diff(x)))
    y0g, Ag, xcg, wg = _moment_guess(x, y)
    wmin, wmax = 2.0 * dx, 4.0 * span
    wg = min(max(wg, 1.01 * wmin), 0.99 * wmax)
    y0_lo, y0_hi = float(y.min()) - 2.0 * rise, float(y.min()) + 0.5 * rise

    if not per_flank:
        p0 = [y0g, Ag, xcg, wg]
        lo = [y0_lo, 1e-9 * Ag, float(x[0]), wmin]
        hi = [y0_hi, 1e3 * Ag, float(x[-1]), wmax]
        try:
            popt, pcov = curve_fit(gaussian, x, y, p0=p0, bounds=(lo, hi), method="trf",
                                   x_scale="jac", maxfev=20000)
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"Gaussian fit did not converge: {exc}") from None
        y0, A, xc, w = (float(v) for v in popt)
        S = 2.0 * A * EXP_M_HALF / (w * w * SQRT_HALF_PI)
        # dS/dA = S/A, dS/dw = -2S/w
        dS = se_of(pcov, np.array([0.0, S / A, 0.0, -2.0 * S / w]))
        ang, ang_se = angle_and_se(S, dS)
        perr = np.sqrt(np.clip(np.diag(pcov), 0.0, None))
        stderr = dict(zip(("y0", "A", "xc", "w"), (float(v) for v in perr)))
        stderr.update(left_deg=ang_se, right_deg=ang_se, angle_deg=ang_se)
        result = GaussianAoR(angle_deg=ang, left_deg=ang, right_deg=ang,
                             r_squared=r_squared(y, gaussian(x, *popt)),
                             y0=y0, A=A, xc=xc, w=w, stderr=stderr, per_flank=False,
                             A_left=A, A_right=A, w_left=w, w_right=w, n_points=int(x.size))
    else:
        Hg = float(y.max()) - y0g
        k = int(np.argmax(y))
        p0 = [y0g, Hg, float(x[k]), wg, wg]
        lo = [y0_lo, 1e-6 * rise, float(x[0]), wmin, wmin]
        hi = [y0_hi, 10.0 * rise, float(x[-1]), wmax, wmax]
        try:
            popt, pcov = curve_fit(split_gaussian, x, y, p0=p0, bounds=(lo, hi), method="trf",
                                   x_scale="jac", maxfev=20000)
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"Gaussian fit did not converge: {exc}") from None
        y0, H, xc, wl, wr = (float(v) for v in popt)
        c = 2.0 * EXP_M_HALF
        Sl, Sr = c * H / wl, c * H / wr
        left, left_se = angle_and_se(Sl, se_of(pcov, np.array([0, c / wl, 0, -Sl / wl, 0])))
        right, right_se = angle_and_se(Sr, se_of(pcov, np.array([0, c / wr, 0, 0, -Sr / wr])))
        mean_se = 0.5 * math.hypot(left_se, right_se)  # flanks' covariance neglected
        Al, Ar = H * wl * SQRT_HALF_PI, H * wr * SQRT_HALF_PI
        A = 0.5 * (Al + Ar)
        w = 0.5 * (wl + wr)
        g_A = SQRT_HALF_PI * np.array([0, w, 0, H / 2, H / 2])
        g_w = np.array([0, 0, 0, 0.5, 0.5])
        perr = np.sqrt(np.clip(np.diag(pcov), 0.0, None))
        stderr = {"y0": float(perr[0]), "A": se_of(pcov, g_A), "xc": float(perr[2]),
                  "w": se_of(pcov, g_w), "H": float(perr[1]), "w_left": float(perr[3]),
                  "w_right": float(perr[4]), "left_deg": left_se, "right_deg": right_se,
                  "angle_deg": mean_se}
        result = GaussianAoR(angle_deg=0.5 * (left + right), left_deg=left, right_deg=right,
                             r_squared=r_squared(y, split_gaussian(x, *popt)),
                             y0=y0, A=A, xc=xc, w=w, stderr=stderr, per_flank=True,
                             A_left=Al, A_right=Ar, w_left=wl, w_right=wr,
                             n_points=int(x.size))

    (xl, _), (xr, _) = result.inflection_mm
    if inside_only and (xl < x[0] or xr > x[-1]):
        raise InputError(
            "Gaussian fit puts an inflection point outside the profile "
            f"({xl:.3g}..{xr:.3g} mm vs {x[0]:.3g}..{x[-1]:.3g} mm): not a heap-shaped profile"
        )
    return result


def height_diameter_aor(profile: Profile) -> float:
    """AoR (degrees) from height and base diameter: ``arctan(2 H / D)``.

    ``H`` is the crest height above the base (``y = 0``) and ``D`` the profile's
    footprint width (first to last point).
    """
    check_profile(profile)
    if len(profile) < 2 or profile.base_width_mm <= 0:
        raise InputError("profile too short to measure a base diameter")
    H = profile.height_mm
    if H <= 0:
        raise InputError("profile is flat: no height above the base")
    return math.degrees(math.atan(2.0 * H / profile.base_width_mm))


def line_fit_aor(profile: Profile, *, height_range: tuple[float, float] | None = (0.2, 0.8),
                 tol_mm: float | None = None) -> LineAoR:
    """AoR from a straight line fitted to each flank.

    Each flank (left and right of the crest) is fitted by least squares on the
    points whose height lies in ``height_range`` (fractions of the crest height
    above the base, default 20-80 %). With ``height_range=None`` the straight
    segment is found automatically: the widest height window whose line fit has
    an rms residual within ``tol_mm`` (default: 1 % of the crest height). A heap cut
    high up (by a disc rim) is measured on what is left of its flanks in the window.
    """
    x, y = _check_fittable(profile, both_flanks=False)
    k = int(np.argmax(y))
    crest, base = float(y[k]), 0.0
    if crest <= base:
        raise InputError("profile is flat: no height above the base")
    tol = tol_mm if tol_mm is not None else 0.01 * (crest - base)
    out = {}
    for side, xf, yf in (("left", x[:k + 1], y[:k + 1]), ("right", x[k:], y[k:])):
        sel = flank_window(xf, yf, base, crest, height_range, tol)
        if np.count_nonzero(sel) < 3:
            raise InputError(f"profile too short to fit a line to the {side} flank")
        m, b, r2, _ = line_lsq(xf[sel], yf[sel])
        out[side] = (math.degrees(math.atan(abs(m))), (float(xf[sel][0]), float(xf[sel][-1])), r2,
                     (m, b))
    return LineAoR(angle_deg=0.5 * (out["left"][0] + out["right"][0]),
                   left_deg=out["left"][0], right_deg=out["right"][0],
                   left_segment_mm=out["left"][1], right_segment_mm=out["right"][1],
                   left_r_squared=out["left"][2], right_r_squared=out["right"][2],
                   left_line=out["left"][3], right_line=out["right"][3])
