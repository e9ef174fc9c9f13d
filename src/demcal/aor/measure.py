"""Photos → angles: the measurement behind ``demcal aor image`` (and the demo).

Keeps the CLI thin: everything a user sees in the JSON is assembled here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pathlib import Path

import numpy as np

from demcal.aor.fit import Profile, gaussian_aor, height_diameter_aor, line_fit_aor
from demcal.aor.image import PhotoProfile, photo_profile
from demcal.errors import InputError

__all__ = ["measure_photo", "measure_photos", "measure_profile", "read_profile_csv",
           "read_particles", "summarize"]


def _finite(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def measure_photo(path, *, base_diameter_mm: float | None = None,
                  mm_per_px: float | None = None, per_flank: bool = False,
                  threshold: float | None = None, heap: str = "auto",
                  tilt_deg: float | None = None, correct_tilt: bool = True,
                  base_row: float | None = None) -> tuple[dict, PhotoProfile, object]:
    """Measure one photo: (JSON-ready record, the photo's profile, the Gaussian fit)."""
    pp = photo_profile(path, base_diameter_mm=base_diameter_mm, mm_per_px=mm_per_px,
                       threshold=threshold, heap=heap, tilt_deg=tilt_deg,
                       correct_tilt=correct_tilt, base_row=base_row)
    try:
        fit, rec = measure_profile(pp.profile, per_flank=per_flank)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    rec = {
        "path": str(path),
        **{k: rec[k] for k in ("angle_deg", "left_deg", "right_deg", "r_squared", "method",
                               "per_flank")},
        "tilt_deg": pp.tilt_deg,
        "mm_per_px": pp.mm_per_px,
        "threshold": pp.threshold,
        "heap": "dark" if pp.heap_is_dark else "light",
        **{k: v for k, v in rec.items() if k not in ("angle_deg", "left_deg", "right_deg",
                                                     "r_squared", "method", "per_flank")},
    }
    return rec, pp, fit


def measure_profile(profile: Profile, *, per_flank: bool = False) -> tuple[object, dict]:
    """All estimators on one profile: (the Gaussian fit, a JSON-ready record)."""
    fit = gaussian_aor(profile, per_flank=per_flank)
    hd = height_diameter_aor(profile)
    try:
        line = line_fit_aor(profile)
        line_l, line_r = line.left_deg, line.right_deg
    except InputError:
        line_l = line_r = math.nan
    rec = {
        "angle_deg": fit.angle_deg,
        "left_deg": fit.left_deg,
        "right_deg": fit.right_deg,
        "r_squared": fit.r_squared,
        "method": "gaussian",
        "per_flank": bool(per_flank),
        "height_mm": profile.height_mm,
        "base_width_mm": profile.base_width_mm,
        "height_diameter_deg": hd,
        "line_left_deg": _finite(line_l),
        "line_right_deg": _finite(line_r),
        "fit": {"y0": fit.y0, "A": fit.A, "xc": fit.xc, "w": fit.w,
                **({"w_left": fit.w_left, "w_right": fit.w_right} if per_flank else {})},
        "stderr": {k: _finite(v) for k, v in fit.stderr.items()},
        "n_points": fit.n_points,
    }
    return fit, rec


def read_profile_csv(path) -> Profile:
    """A profile from a CSV/whitespace table of two columns, x and y in mm (header optional)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read as text ({type(exc).__name__})") from None
    rows = []
    for i, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").replace(";", " ").split()
        try:
            vals = [float(v) for v in parts[:2]]
        except ValueError:
            if not rows:
                continue                     # a header line
            raise InputError(f"{p}:{i}: not a number: {line[:40]!r}") from None
        if len(vals) < 2:
            raise InputError(f"{p}:{i}: need two columns (x_mm, y_mm)")
        rows.append(vals)
    if not rows:
        raise InputError(f"{p}: no data rows (need two columns x_mm, y_mm)")
    a = np.array(rows)
    order = np.argsort(a[:, 0], kind="stable")
    a = a[order]
    if np.any(np.diff(a[:, 0]) == 0):
        raise InputError(f"{p}: repeated x values")
    return Profile(a[:, 0], a[:, 1])


def read_particles(path, frame: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centres (N, 3) and radii (N,) in m from a trajectory or checkpoint ``.npz``.

    Reads ``x`` (T, N, 3) at ``frame`` (default the last) or ``x``/``position`` (N, 3),
    and ``radius`` (N,).
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    try:
        data = np.load(p, allow_pickle=False)
    except Exception:
        raise InputError(f"{p}: not a NumPy .npz file") from None
    with data:
        keys = set(data.files)
        xkey = "x" if "x" in keys else "position" if "position" in keys else None
        if xkey is None or "radius" not in keys:
            raise InputError(f"{p}: needs arrays 'x' (or 'position') and 'radius'")
        x = np.asarray(data[xkey], dtype=float)
        r = np.asarray(data["radius"], dtype=float)
    if x.ndim == 3:
        if not -x.shape[0] <= frame < x.shape[0]:
            raise InputError(f"{p}: frame {frame} out of range (0..{x.shape[0] - 1})")
        x = x[frame]
    if x.ndim != 2 or x.shape[-1] != 3:
        raise InputError(f"{p}: '{xkey}' must be (T, N, 3) or (N, 3), got {x.shape}")
    return x, r


def summarize(angles: Sequence[float]) -> tuple[float, float | None]:
    """Mean and sample standard deviation (ddof = 1; None for a single value)."""
    a = np.asarray(angles, dtype=float)
    return float(a.mean()), (float(a.std(ddof=1)) if a.size > 1 else None)


def measure_photos(paths: Sequence, **kwargs) -> tuple[dict, list, list]:
    """Measure replicate photos: ({"photos": [...], "mean_deg", "sd_deg"}, profiles, fits)."""
    if not paths:
        raise InputError("no photo given")
    if (kwargs.get("base_diameter_mm") is None) == (kwargs.get("mm_per_px") is None):
        raise InputError("give exactly one scale: --base-diameter-mm or --mm-per-px")
    recs, pps, fits = [], [], []
    for p in paths:
        rec, pp, fit = measure_photo(p, **kwargs)
        recs.append(rec)
        pps.append(pp)
        fits.append(fit)
    mean, sd = summarize([r["angle_deg"] for r in recs])
    return {"photos": recs, "mean_deg": mean, "sd_deg": sd}, pps, fits
