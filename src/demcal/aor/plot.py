"""Figures of AoR measurements: a profile with its fit, or a photo with everything drawn on it.

Uses matplotlib's object API with the Agg canvas (no pyplot state, no display needed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from demcal.errors import InputError

__all__ = ["plot_profile_fit", "plot_photo_fits"]


def _tangent_segments(fit, x_lo: float, x_hi: float):
    """Tangent lines at the two inflection points, clipped to the fit's base and crest."""
    (xl, yl), (xr, yr) = fit.inflection_mm
    sl, sr = fit.slopes
    base, crest = fit.y0, fit.y0 + fit.peak_height
    segs = []
    for (xi, yi, s) in ((xl, yl, sl), (xr, yr, sr)):
        # from the base level to the crest level along the tangent
        xa, xb = xi + (base - yi) / s, xi + (crest - yi) / s
        xa, xb = np.clip([xa, xb], x_lo, x_hi)
        segs.append(((xa, xb), (yi + s * (xa - xi), yi + s * (xb - xi))))
    return segs


def _label(fit) -> str:
    se = fit.stderr
    return (f"left {fit.left_deg:.2f}°  right {fit.right_deg:.2f}°  mean {fit.angle_deg:.2f}°"
            f" ± {se.get('angle_deg', math.nan):.2f}°   R² = {fit.r_squared:.4f}")


def _save(fig: Figure, path) -> None:
    path = Path(path)
    if path.parent and not path.parent.exists():
        raise InputError(f"{path.parent}: no such directory for the plot")
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)


def plot_profile_fit(profile, fit, path, title: str | None = None) -> None:
    """Write a PNG of the profile (mm), the fitted Gaussian, inflection points and tangents.

    ``fit`` is a :class:`demcal.aor.fit.GaussianAoR`; the angles are written on the figure.
    """
    x, y = profile.x_mm, profile.y_mm
    fig = Figure(figsize=(8, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(x, y, ".", ms=2.5, color="0.35", label="profile")
    xs = np.linspace(x[0], x[-1], 600)
    ax.plot(xs, fit.evaluate(xs), "-", color="tab:blue", lw=1.6,
            label="Gaussian fit" + (" (per flank)" if fit.per_flank else ""))
    for (xa, xb), (ya, yb) in _tangent_segments(fit, x[0], x[-1]):
        ax.plot([xa, xb], [ya, yb], "--", color="tab:red", lw=1.2)
    (xl, yl), (xr, yr) = fit.inflection_mm
    ax.plot([xl, xr], [yl, yr], "o", color="tab:red", ms=6, label="inflection points")
    ax.text(xl, yl, f"  {fit.left_deg:.1f}°", ha="right", va="bottom", color="tab:red")
    ax.text(xr, yr, f"  {fit.right_deg:.1f}°", ha="left", va="bottom", color="tab:red")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("height (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title((title + "\n" if title else "") + _label(fit), fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def plot_photo_fits(measurements: Sequence, fits: Sequence, path,
                    titles: Sequence[str] | None = None) -> None:
    """Write one PNG with a panel per photo: the photo, its contour, fit, inflection
    points and tangent lines drawn in image coordinates, and the angles written on it.

    ``measurements`` are :class:`demcal.aor.image.PhotoProfile` objects (they know
    how to map profile mm back to image pixels).
    """
    n = len(measurements)
    fig = Figure(figsize=(9, 4.6 * n))
    for i, (m, fit) in enumerate(zip(measurements, fits)):
        ax = fig.add_subplot(n, 1, i + 1)
        ax.imshow(m.preview, cmap="gray" if m.preview.ndim == 2 else None,
                  extent=m.preview_extent, interpolation="bilinear")
        x, y = m.profile.x_mm, m.profile.y_mm
        c, r = m.mm_to_px(x, y)
        ax.plot(c, r, "-", color="yellow", lw=1.0, label="contour")
        xs = np.linspace(x[0], x[-1], 600)
        c, r = m.mm_to_px(xs, fit.evaluate(xs))
        ax.plot(c, r, "-", color="cyan", lw=1.4, label="Gaussian fit")
        bc, br = m.mm_to_px(np.array([x[0], x[-1]]), np.zeros(2))
        ax.plot(bc, br, "-", color="lime", lw=1.0, label="base line")
        for (xa, xb), (ya, yb) in _tangent_segments(fit, x[0], x[-1]):
            c, r = m.mm_to_px(np.array([xa, xb]), np.array([ya, yb]))
            ax.plot(c, r, "--", color="red", lw=1.3)
        (xl, yl), (xr, yr) = fit.inflection_mm
        c, r = m.mm_to_px(np.array([xl, xr]), np.array([yl, yr]))
        ax.plot(c, r, "o", color="red", ms=6, label="inflection points")
        ax.text(c[0], r[0], f"{fit.left_deg:.1f}°  ", ha="right", va="bottom", color="red",
                fontsize=11, fontweight="bold")
        ax.text(c[1], r[1], f"  {fit.right_deg:.1f}°", ha="left", va="bottom", color="red",
                fontsize=11, fontweight="bold")
        h, w = m.shape
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.legend(loc="upper right", fontsize=7)
        head = titles[i] if titles else str(m.path)
        ax.set_title(f"{head}   tilt {m.tilt_deg:+.2f}°, {m.mm_per_px:.4g} mm/px\n{_label(fit)}",
                     fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    _save(fig, path)
