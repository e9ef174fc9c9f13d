"""Angle of repose of one flank (a half heap: a lifting-box test, a column collapse, a heap
against a wall) from its profile: half-Gaussian inflection fit with the centre pinned at the
crest, height/run, and a line fit of the flank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit

from demcal.aor.lsq import EXP_M_HALF, angle_and_se, flank_window, line_lsq, r_squared, se_of
from demcal.aor.profile import MIN_POINTS, Profile, check_profile
from demcal.errors import InputError

__all__ = ["FLANK_SIDES", "HalfGaussianAoR", "flank_points", "half_gaussian_aor",
           "height_run_aor", "line_fit_flank"]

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
    check_profile(profile)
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
    c = 2.0 * EXP_M_HALF
    S = c * H / w
    ang, ang_se = angle_and_se(S, se_of(pcov, np.array([0.0, c / w, -S / w])))
    perr = np.sqrt(np.clip(np.diag(pcov), 0.0, None))
    stderr = {"y0": float(perr[0]), "H": float(perr[1]), "w": float(perr[2]),
              "angle_deg": ang_se, f"{flank}_deg": ang_se}
    res = HalfGaussianAoR(angle_deg=ang, flank=flank, r_squared=r_squared(yf, model(xf, *popt)),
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
    sel = flank_window(xf, yf, 0.0, crest, height_range, tol)
    if np.count_nonzero(sel) < 3:
        raise InputError(f"profile too short to fit a line to the {flank} flank")
    m, b, r2, _ = line_lsq(xf[sel], yf[sel])
    return (math.degrees(math.atan(abs(m))), (float(xf[sel][0]), float(xf[sel][-1])), r2,
            (m, b))
