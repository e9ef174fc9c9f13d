"""Angle of repose from a heap's profile (its upper contour, in mm).

Three estimators, all taking a :class:`Profile` so that photographs
(:mod:`demcal.aor.image`) and simulated heaps (:mod:`demcal.aor.render`) are
measured by the same code:

- :func:`gaussian_aor` — the Gaussian inflection method of Luo et al. (2018):
  fit ``y = y0 + A/(w*sqrt(pi/2)) * exp(-2 (x - xc)^2 / w^2)``; the inflection
  points are at ``x = xc ± w/2`` where the slope is
  ``|S| = 2 A exp(-1/2) / (w^2 sqrt(pi/2))`` and the angle is ``arctan |S|``.
- :func:`height_diameter_aor` — ``arctan(2 H / D)``.
- :func:`line_fit_aor` — a least-squares line through the straight part of each flank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import curve_fit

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
    "HalfGaussianAoR",
    "half_gaussian_aor",
    "height_run_aor",
    "line_fit_flank",
    "flank_points",
]

#: Fewest profile points a fit accepts (4 parameters need a margin of data).
MIN_POINTS = 12
_SQRT_HALF_PI = math.sqrt(math.pi / 2.0)
_EXP_M_HALF = math.exp(-0.5)


@dataclass(frozen=True, eq=False)
class Profile:
    """A heap's upper contour seen from the side, base at ``y = 0``.

    Attributes
    ----------
    x_mm : (n,) float array, strictly increasing, horizontal position in mm.
    y_mm : (n,) float array, height above the base in mm.
    """

    x_mm: np.ndarray
    y_mm: np.ndarray

    def __post_init__(self) -> None:
        x = np.asarray(self.x_mm, dtype=float).reshape(-1)
        y = np.asarray(self.y_mm, dtype=float).reshape(-1)
        if x.shape != y.shape:
            raise InputError(f"profile x and y differ in length ({x.size} and {y.size})")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise InputError("profile holds NaN or infinite values")
        if x.size > 1 and np.any(np.diff(x) <= 0):
            raise InputError("profile x must be strictly increasing")
        object.__setattr__(self, "x_mm", x)
        object.__setattr__(self, "y_mm", y)

    def __len__(self) -> int:
        return int(self.x_mm.size)

    @property
    def height_mm(self) -> float:
        """Crest height above the base (mm)."""
        return float(self.y_mm.max()) if self.x_mm.size else 0.0

    @property
    def base_width_mm(self) -> float:
        """Width of the profile's footprint (mm)."""
        return float(self.x_mm[-1] - self.x_mm[0]) if self.x_mm.size else 0.0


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
            return self.A_left / (self.w_left * _SQRT_HALF_PI)
        return self.A / (self.w * _SQRT_HALF_PI)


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
    return y0 + A / (w * _SQRT_HALF_PI) * np.exp(-2.0 * (x - xc) ** 2 / (w * w))


def split_gaussian(x, y0: float, H: float, xc: float, wl: float, wr: float):
    """Two half-Gaussians of widths ``wl`` (x < xc) and ``wr`` joined at the crest ``y0 + H``."""
    x = np.asarray(x, dtype=float)
    w = np.where(x < xc, wl, wr)
    return y0 + H * np.exp(-2.0 * (x - xc) ** 2 / (w * w))


def _check_fittable(profile: Profile, both_flanks: bool = True) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(profile, Profile):
        raise InputError(f"expected a Profile, got {type(profile).__name__}")
    x, y = profile.x_mm, profile.y_mm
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
    A = (float(y.max()) - y0) * w * _SQRT_HALF_PI
    return y0, max(A, area * 1e-3), xc, w


def _r_squared(y: np.ndarray, yfit: np.ndarray) -> float:
    ss_res = float(np.sum((y - yfit) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan


def _angle_and_se(S: float, dS: float) -> tuple[float, float]:
    """Angle (deg) of slope S and its standard error from that of S (delta method)."""
    return math.degrees(math.atan(abs(S))), math.degrees(abs(dS) / (1.0 + S * S))


def _se(pcov: np.ndarray, grad: np.ndarray) -> float:
    v = float(grad @ pcov @ grad)
    return math.sqrt(v) if v >= 0 and math.isfinite(v) else math.nan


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
        S = 2.0 * A * _EXP_M_HALF / (w * w * _SQRT_HALF_PI)
        # dS/dA = S/A, dS/dw = -2S/w
        dS = _se(pcov, np.array([0.0, S / A, 0.0, -2.0 * S / w]))
        ang, ang_se = _angle_and_se(S, dS)
        perr = np.sqrt(np.clip(np.diag(pcov), 0.0, None))
        stderr = dict(zip(("y0", "A", "xc", "w"), (float(v) for v in perr)))
        stderr.update(left_deg=ang_se, right_deg=ang_se, angle_deg=ang_se)
        result = GaussianAoR(angle_deg=ang, left_deg=ang, right_deg=ang,
                             r_squared=_r_squared(y, gaussian(x, *popt)),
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
        c = 2.0 * _EXP_M_HALF
        Sl, Sr = c * H / wl, c * H / wr
        left, left_se = _angle_and_se(Sl, _se(pcov, np.array([0, c / wl, 0, -Sl / wl, 0])))
        right, right_se = _angle_and_se(Sr, _se(pcov, np.array([0, c / wr, 0, 0, -Sr / wr])))
        mean_se = 0.5 * math.hypot(left_se, right_se)  # flanks' covariance neglected
        Al, Ar = H * wl * _SQRT_HALF_PI, H * wr * _SQRT_HALF_PI
        A = 0.5 * (Al + Ar)
        w = 0.5 * (wl + wr)
        g_A = _SQRT_HALF_PI * np.array([0, w, 0, H / 2, H / 2])
        g_w = np.array([0, 0, 0, 0.5, 0.5])
        perr = np.sqrt(np.clip(np.diag(pcov), 0.0, None))
        stderr = {"y0": float(perr[0]), "A": _se(pcov, g_A), "xc": float(perr[2]),
                  "w": _se(pcov, g_w), "H": float(perr[1]), "w_left": float(perr[3]),
                  "w_right": float(perr[4]), "left_deg": left_se, "right_deg": right_se,
                  "angle_deg": mean_se}
        result = GaussianAoR(angle_deg=0.5 * (left + right), left_deg=left, right_deg=right,
                             r_squared=_r_squared(y, split_gaussian(x, *popt)),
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
    if not isinstance(profile, Profile):
        raise InputError(f"expected a Profile, got {type(profile).__name__}")
    if len(profile) < 2 or profile.base_width_mm <= 0:
        raise InputError("profile too short to measure a base diameter")
    H = profile.height_mm
    if H <= 0:
        raise InputError("profile is flat: no height above the base")
    return math.degrees(math.atan(2.0 * H / profile.base_width_mm))


def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares line: (slope, intercept, R², rms residual)."""
    A = np.vstack([x, np.ones_like(x)]).T
    (m, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - (m * x + b)
    return float(m), float(b), _r_squared(y, m * x + b), float(np.sqrt(np.mean(res**2)))


def _flank_window(xf: np.ndarray, yf: np.ndarray, base: float, crest: float,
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
            *_, rms = _line(xf[sel], yf[sel])
            if rms <= tol:
                return sel
    return best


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
        sel = _flank_window(xf, yf, base, crest, height_range, tol)
        if np.count_nonzero(sel) < 3:
            raise InputError(f"profile too short to fit a line to the {side} flank")
        m, b, r2, _ = _line(xf[sel], yf[sel])
        out[side] = (math.degrees(math.atan(abs(m))), (float(xf[sel][0]), float(xf[sel][-1])), r2,
                     (m, b))
    return LineAoR(angle_deg=0.5 * (out["left"][0] + out["right"][0]),
                   left_deg=out["left"][0], right_deg=out["right"][0],
                   left_segment_mm=out["left"][1], right_segment_mm=out["right"][1],
                   left_r_squared=out["left"][2], right_r_squared=out["right"][2],
                   left_line=out["left"][3], right_line=out["right"][3])


# --- One flank: half heaps (a lifting-box test, a column collapse, a heap against a wall) ---

FLANK_SIDES = ("left", "right")


@dataclass(frozen=True)
class HalfGaussianAoR:
    """Result of the inflection method on one flank (a half heap).

    The flank is fitted by a half Gaussian ``y0 + H exp(-2 (x - xc)^2 / w^2)`` whose
    centre ``xc`` is pinned at the crest column (the heap's highest point, at the
    wall); ``flank`` names the flank fitted (``left``: the heap rises from the left
    to its crest). ``angle_deg`` is that flank's angle; the other side's angle is NaN.
    ``stderr`` holds the standard errors of ``y0``, ``H``, ``w`` and ``angle_deg``,
    given the crest column (the uncertainty of the crest's position on a rough flat
    top is not included).
    """

    angle_deg: float
    flank: str
    r_squared: float
    y0: float
    H: float
    xc: float
    w: float
    stderr: dict[str, float]
    n_points: int = 0
    x_range_mm: tuple[float, float] = (math.nan, math.nan)
    per_flank: bool = False

    @property
    def left_deg(self) -> float:
        """The left flank's angle (NaN for a right flank)."""
        return self.angle_deg if self.flank == "left" else math.nan

    @property
    def right_deg(self) -> float:
        """The right flank's angle (NaN for a left flank)."""
        return self.angle_deg if self.flank == "right" else math.nan

    @property
    def peak_height(self) -> float:
        """Height of the fitted crest above ``y0`` (mm)."""
        return self.H

    @property
    def inflection_point_mm(self) -> tuple[float, float]:
        """(x, y) of the flank's inflection point, ``x = xc ∓ w/2`` (mm)."""
        x = self.xc - self.w / 2.0 if self.flank == "left" else self.xc + self.w / 2.0
        return x, float(self.evaluate(x))

    @property
    def slope(self) -> float:
        """dy/dx at the inflection point (> 0 on a left flank, < 0 on a right one)."""
        s = math.tan(math.radians(self.angle_deg))
        return s if self.flank == "left" else -s

    def evaluate(self, x) -> np.ndarray:
        """The fitted half Gaussian at ``x`` (mm); NaN beyond the crest (where the wall is)."""
        x = np.asarray(x, dtype=float)
        y = self.y0 + self.H * np.exp(-2.0 * (x - self.xc) ** 2 / (self.w * self.w))
        beyond = x > self.xc if self.flank == "left" else x < self.xc
        return np.where(beyond, np.nan, y)


def _check_flank(flank: str) -> None:
    if flank not in FLANK_SIDES:
        raise InputError(f"flank must be 'left' or 'right', got {flank!r}")


def _crest_index(y: np.ndarray, flank: str) -> int:
    """Index of the crest of a half heap: its highest point, nearest the wall among ties.

    Points within the profile's roughness of the maximum (2.5 σ, σ from the median
    absolute second difference, at least 0.5 % of the height) count as the top; of
    those the one nearest the wall side is the crest, so that noise on a flat top
    next to the wall does not move the crest away from it.
    """
    if y.size < 3:
        return int(np.argmax(y))
    d2 = np.diff(y, 2)
    sigma = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
    tol = max(2.5 * sigma, 0.005 * float(y.max() - y.min()))
    top = np.flatnonzero(y >= y.max() - tol)
    return int(top[-1] if flank == "left" else top[0])


def flank_points(profile: Profile, flank: str) -> tuple[np.ndarray, np.ndarray]:
    """The points of one flank, from the toe to the crest (the highest point) inclusive.

    ``left``: the points left of the crest (the heap rises to a crest at its right);
    ``right``: those right of it. The crest is the highest point, the one nearest the
    wall among points within the profile's roughness of the maximum. Raises
    :class:`InputError` if that flank is too
    short, flat, or does not come down to below half the crest height.
    """
    if not isinstance(profile, Profile):
        raise InputError(f"expected a Profile, got {type(profile).__name__}")
    _check_flank(flank)
    x, y = profile.x_mm, profile.y_mm
    if x.size == 0:
        raise InputError("profile is empty")
    k = _crest_index(y, flank)
    xf, yf = (x[:k + 1], y[:k + 1]) if flank == "left" else (x[k:], y[k:])
    if xf.size < MIN_POINTS:
        raise InputError(f"the {flank} flank is too short to fit: {xf.size} points "
                         f"(need at least {MIN_POINTS}); is the {flank} flank in view?")
    span = float(xf[-1] - xf[0])
    rise = float(yf.max() - yf.min())
    if rise <= 0.01 * span:
        raise InputError(f"profile is flat: its {flank} flank rises {rise:.3g} mm over "
                         f"{span:.3g} mm (no heap to fit)")
    if np.count_nonzero(yf < 0.5 * yf.max()) < 2:              # base at y = 0
        raise InputError(f"the {flank} flank does not come down below half the crest height "
                         "(is the toe in view?)")
    return xf, yf


def half_gaussian_aor(profile: Profile, flank: str) -> HalfGaussianAoR:
    """Angle of repose of one flank by the inflection method, centre pinned at the crest.

    Fits ``y = y0 + H exp(-2 (x - xc)^2 / w^2)`` to the points of ``flank`` (see
    :func:`flank_points`) with ``xc`` fixed at the crest column, by bounded
    trust-region least squares in ``(y0, H, w)`` (started at ``y0`` = lowest point,
    ``H`` = crest height, ``w`` from the half-height run ``d``: ``w = d sqrt(2/ln 2)``).
    The inflection point is at ``x = xc ∓ w/2``, where the slope is
    ``|S| = 2 H e^(-1/2) / w``, and the AoR is ``arctan |S|`` — the same angle the
    study's symmetric fit gives for a full Gaussian heap (Luo et al. 2018), since
    ``A / (w sqrt(pi/2)) = H``. Mirroring the data instead would make the fit see
    a kink at the crest whenever the crest is not exactly at the wall.
    """
    xf, yf = flank_points(profile, flank)
    xc = float(xf[-1] if flank == "left" else xf[0])
    span = float(xf[-1] - xf[0])
    rise = float(yf.max() - yf.min())
    dx = float(np.median(np.diff(xf)))
    y0g = float(yf.min())
    Hg = float(yf.max()) - y0g
    below = np.abs(xf - xc)[yf < y0g + 0.5 * Hg]
    d = float(below.min()) if below.size else 0.5 * span
    wmin, wmax = 2.0 * dx, 8.0 * span
    wg = min(max(d * math.sqrt(2.0 / math.log(2.0)), 1.01 * wmin), 0.99 * wmax)

    def model(x, y0, H, w):
        return y0 + H * np.exp(-2.0 * (x - xc) ** 2 / (w * w))

    lo = [y0g - 2.0 * rise, 1e-6 * rise, wmin]
    hi = [y0g + 0.5 * rise, 10.0 * rise, wmax]
    try:
        popt, pcov = curve_fit(model, xf, yf, p0=[y0g, Hg, wg], bounds=(lo, hi), method="trf",
                               x_scale="jac", maxfev=20000)
    except (RuntimeError, ValueError) as exc:
        raise InputError(f"half-Gaussian fit did not converge: {exc}") from None
    y0, H, w = (float(v) for v in popt)
    c = 2.0 * _EXP_M_HALF
    S = c * H / w
    ang, ang_se = _angle_and_se(S, _se(pcov, np.array([0.0, c / w, -S / w])))
    perr = np.sqrt(np.clip(np.diag(pcov), 0.0, None))
    stderr = {"y0": float(perr[0]), "H": float(perr[1]), "w": float(perr[2]),
              "angle_deg": ang_se, f"{flank}_deg": ang_se}
    res = HalfGaussianAoR(angle_deg=ang, flank=flank, r_squared=_r_squared(yf, model(xf, *popt)),
                          y0=y0, H=H, xc=xc, w=w, stderr=stderr, n_points=int(xf.size),
                          x_range_mm=(float(xf[0]), float(xf[-1])))
    xi, _ = res.inflection_point_mm
    if not (xf[0] <= xi <= xf[-1]):
        raise InputError(f"half-Gaussian fit puts the inflection point outside the {flank} "
                         f"flank ({xi:.3g} mm vs {xf[0]:.3g}..{xf[-1]:.3g} mm): not a "
                         "heap-shaped flank")
    return res


def height_run_aor(profile: Profile, flank: str) -> float:
    """AoR (degrees) of a half heap from its height and run: ``arctan(H / L)``.

    ``H`` is the crest height above the base (``y = 0``), ``L`` the horizontal run
    from the crest (its highest point, at the wall) to the toe (the flank's end):
    the one-flank counterpart of ``arctan(2 H / D)``.
    """
    xf, yf = flank_points(profile, flank)
    H = float(yf.max())
    run = float(xf[-1] - xf[0])
    if H <= 0 or run <= 0:
        raise InputError("profile is flat: no height above the base")
    return math.degrees(math.atan(H / run))


def line_fit_flank(profile: Profile, flank: str, *,
                   height_range: tuple[float, float] | None = (0.2, 0.8),
                   tol_mm: float | None = None) -> tuple[float, tuple[float, float], float,
                                                         tuple[float, float]]:
    """Line fit of one flank, as :func:`line_fit_aor` does for each flank of a full heap.

    Least squares on the flank's points whose height lies in ``height_range``
    (fractions of the crest height above the base, default 20-80 %).
    Returns ``(angle_deg, (x_start, x_end) mm, R², (slope, intercept))``.
    """
    xf, yf = flank_points(profile, flank)
    crest = float(yf.max())
    tol = tol_mm if tol_mm is not None else 0.01 * crest
    sel = _flank_window(xf, yf, 0.0, crest, height_range, tol)
    if np.count_nonzero(sel) < 3:
        raise InputError(f"profile too short to fit a line to the {flank} flank")
    m, b, r2, _ = _line(xf[sel], yf[sel])
    return (math.degrees(math.atan(abs(m))), (float(xf[sel][0]), float(xf[sel][-1])), r2,
            (m, b))
