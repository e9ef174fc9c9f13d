"""Figures of AoR measurements: a profile with its fit, or a photo with everything drawn on it.

Uses matplotlib's object API with the Agg canvas (no pyplot state, no display needed).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from demcal.errors import InputError

__all__ = ["plot_profile_fit", "plot_photo_fits", "plot_photo_results", "plot_path"]


def _inflections(fit) -> list[tuple[float, float, float, float]]:
    """(x, y, slope, angle °) at each inflection point: two for a heap, one for a half heap."""
    if hasattr(fit, "inflection_point_mm"):              # HalfGaussianAoR
        x, y = fit.inflection_point_mm
        return [(x, y, fit.slope, fit.angle_deg)]
    (xl, yl), (xr, yr) = fit.inflection_mm
    sl, sr = fit.slopes
    return [(xl, yl, sl, fit.left_deg), (xr, yr, sr, fit.right_deg)]


def _tangent_segments(fit, x_lo: float, x_hi: float):
    """Tangent lines at the inflection points, clipped to the fit's base and crest."""
    base, crest = fit.y0, fit.y0 + fit.peak_height
    segs = []
    for (xi, yi, s, _) in _inflections(fit):
        # from the base level to the crest level along the tangent
        xa, xb = xi + (base - yi) / s, xi + (crest - yi) / s
        xa, xb = np.clip([xa, xb], x_lo, x_hi)
        segs.append(((xa, xb), (yi + s * (xa - xi), yi + s * (xb - xi))))
    return segs


def _label(fit) -> str:
    se = fit.stderr
    if hasattr(fit, "flank"):
        return (f"{fit.flank} flank (half heap) {fit.angle_deg:.2f}° ± "
                f"{se.get('angle_deg', math.nan):.2f}°   R² = {fit.r_squared:.4f}")
    return (f"left {fit.left_deg:.2f}°  right {fit.right_deg:.2f}°  mean {fit.angle_deg:.2f}°"
            f" ± {se.get('angle_deg', math.nan):.2f}°   R² = {fit.r_squared:.4f}")


def plot_path(path, stem: str | None = None) -> Path:
    """Where a plot for ``--plot PATH`` goes: ``PATH/<stem>_fit.png`` if PATH is a directory,
    else PATH (``.png`` added when it has no image suffix)."""
    p = Path(path)
    if p.is_dir():
        return p / f"{stem or 'aor'}_fit.png"
    if p.suffix.lower() not in (".png", ".pdf", ".svg", ".jpg", ".jpeg"):
        p = p.with_name(p.name + ".png")
    return p


def _save(fig: Figure, path) -> None:
    """Write the figure atomically (a temporary file in the same folder, then a rename)."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        raise InputError(f"{path.parent}: no such directory for the plot")
    FigureCanvasAgg(fig)
    fmt = path.suffix.lower().lstrip(".") or "png"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, dpi=110, format="jpeg" if fmt == "jpg" else fmt)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
    pts = _inflections(fit)
    ax.plot([p[0] for p in pts], [p[1] for p in pts], "o", color="tab:red", ms=6,
            label="inflection points")
    for xi, yi, s, ang in pts:
        ax.text(xi, yi, f"  {ang:.1f}°  ", ha="right" if s > 0 else "left", va="bottom",
                color="tab:red")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("height (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title((title + "\n" if title else "") + _label(fit), fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def _draw_photo(ax, m, fit, head: str) -> None:
    """One photo panel: the photo, ROI, contour, fit, base line, tangents, angles."""
    ax.imshow(m.preview, cmap="gray" if m.preview.ndim == 2 else None,
              extent=m.preview_extent, interpolation="bilinear")
    _draw_roi(ax, m.roi)
    x, y = m.profile.x_mm, m.profile.y_mm
    c, r = m.mm_to_px(x, y)
    ax.plot(c, r, "-", color="yellow", lw=1.0, label="contour")
    xs = np.linspace(x[0], x[-1], 600)
    ys = fit.evaluate(xs)
    ok = np.isfinite(ys)
    c, r = m.mm_to_px(xs[ok], ys[ok])
    ax.plot(c, r, "-", color="cyan", lw=1.4,
            label="half Gaussian fit" if hasattr(fit, "flank") else "Gaussian fit")
    bc, br = m.mm_to_px(np.array([x[0], x[-1]]), np.zeros(2))
    ax.plot(bc, br, "-", color="lime", lw=1.0, label="base line")
    for (xa, xb), (ya, yb) in _tangent_segments(fit, x[0], x[-1]):
        c, r = m.mm_to_px(np.array([xa, xb]), np.array([ya, yb]))
        ax.plot(c, r, "--", color="red", lw=1.3)
    pts = _inflections(fit)
    c, r = m.mm_to_px(np.array([p[0] for p in pts]), np.array([p[1] for p in pts]))
    ax.plot(c, r, "o", color="red", ms=6, label="inflection points")
    for ci, ri, (_, _, s, ang) in zip(c, r, pts):
        ax.text(ci, ri, f"  {ang:.1f}°  ", ha="right" if s > 0 else "left", va="bottom",
                color="red", fontsize=11, fontweight="bold")
    h, w = m.shape
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.legend(loc="upper right", fontsize=7)
    seg = f", {m.segmentation} segmentation" if getattr(m, "segmentation", None) else ""
    warn = f"\nwarning: {m.warnings[0]}" if getattr(m, "warnings", ()) else ""
    ax.set_title(f"{head}   tilt {m.tilt_deg:+.2f}°, {m.mm_per_px:.4g} mm/px{seg}\n"
                 f"{_label(fit)}{warn}", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_roi(ax, roi) -> None:
    if roi:
        x0, y0, x1, y1 = roi
        ax.plot([x0 - 0.5, x1 - 0.5, x1 - 0.5, x0 - 0.5, x0 - 0.5],
                [y0 - 0.5, y0 - 0.5, y1 - 0.5, y1 - 0.5, y0 - 0.5], "-", color="magenta",
                lw=1.0, label="region of interest")


def _draw_failure(ax, diag, error: str, head: str) -> None:
    """A failed photo's panel: its grey image, the mask and the contour as far as they got."""
    import textwrap

    if diag.preview is not None:
        pv = diag.preview
        grey = pv if pv.ndim == 2 else pv[..., :3].mean(axis=-1)
        ax.imshow(grey, cmap="gray", extent=diag.preview_extent, interpolation="bilinear")
        if diag.mask is not None:
            overlay = np.zeros(diag.mask.shape + (4,), np.float32)
            overlay[diag.mask] = (1.0, 0.2, 0.2, 0.35)
            ax.imshow(overlay, extent=diag.mask_extent, interpolation="nearest")
            ax.plot([], [], "s", color=(1.0, 0.2, 0.2), alpha=0.5,
                    label=f"mask ({diag.segmentation})")
        _draw_roi(ax, diag.roi)
        if diag.contour_px is not None:
            ax.plot(*diag.contour_px, "-", color="yellow", lw=1.0, label="contour")
        h, w = diag.shape
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7)
    else:
        ax.text(0.5, 0.5, "(no image could be read)", ha="center", va="center",
                transform=ax.transAxes, fontsize=11, color="0.4")
    wrapped = "\n".join(textwrap.wrap(f"error: {error}", 110))
    ax.set_title(f"{head}   FAILED\n{wrapped}", fontsize=9, color="firebrick")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_photo_results(results: Sequence, path, titles: Sequence[str] | None = None) -> None:
    """Write one PNG with a panel per photo, measured or failed.

    ``results`` are :class:`demcal.aor.photos.PhotoResult`: a measured photo is drawn
    as :func:`plot_photo_fits` does; a failed one shows its grey image, the mask and the
    contour as far as they got, and the error.
    """
    n = len(results)
    fig = Figure(figsize=(9, 4.6 * n))
    for i, res in enumerate(results):
        ax = fig.add_subplot(n, 1, i + 1)
        head = titles[i] if titles else str(res.path)
        if res.ok:
            _draw_photo(ax, res.photo, res.fit, head)
        else:
            _draw_failure(ax, res.diagnostics, res.error, head)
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
        _draw_photo(ax, m, fit, titles[i] if titles else str(m.path))
    fig.tight_layout()
    _save(fig, path)
