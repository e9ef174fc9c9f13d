"""Photos → angles: the measurement behind ``demcal aor image`` (and the demo).

Keeps the CLI thin: everything a user sees in the JSON is assembled here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from demcal.aor.fit import gaussian_aor, height_diameter_aor, line_fit_aor
from demcal.aor.image import PhotoProfile, photo_profile
from demcal.errors import InputError

__all__ = ["measure_photo", "measure_photos", "summarize"]


def _finite(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def measure_photo(path, *, base_diameter_mm: float | None = None,
                  mm_per_px: float | None = None, per_flank: bool = False,
                  threshold: float | None = None, heap: str = "auto",
                  tilt_deg: float | None = None, correct_tilt: bool = True
                  ) -> tuple[dict, PhotoProfile, object]:
    """Measure one photo: (JSON-ready record, the photo's profile, the Gaussian fit)."""
    pp = photo_profile(path, base_diameter_mm=base_diameter_mm, mm_per_px=mm_per_px,
                       threshold=threshold, heap=heap, tilt_deg=tilt_deg,
                       correct_tilt=correct_tilt)
    try:
        fit = gaussian_aor(pp.profile, per_flank=per_flank)
        hd = height_diameter_aor(pp.profile)
        try:
            line = line_fit_aor(pp.profile)
            line_l, line_r = line.left_deg, line.right_deg
        except InputError:
            line_l = line_r = math.nan
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    rec = {
        "path": str(path),
        "angle_deg": fit.angle_deg,
        "left_deg": fit.left_deg,
        "right_deg": fit.right_deg,
        "r_squared": fit.r_squared,
        "method": "gaussian",
        "per_flank": bool(per_flank),
        "tilt_deg": pp.tilt_deg,
        "mm_per_px": pp.mm_per_px,
        "threshold": pp.threshold,
        "heap": "dark" if pp.heap_is_dark else "light",
        "height_mm": pp.profile.height_mm,
        "base_width_mm": pp.profile.base_width_mm,
        "height_diameter_deg": hd,
        "line_left_deg": _finite(line_l),
        "line_right_deg": _finite(line_r),
        "fit": {"y0": fit.y0, "A": fit.A, "xc": fit.xc, "w": fit.w,
                **({"w_left": fit.w_left, "w_right": fit.w_right} if per_flank else {})},
        "stderr": {k: _finite(v) for k, v in fit.stderr.items()},
        "n_points": fit.n_points,
    }
    return rec, pp, fit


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
