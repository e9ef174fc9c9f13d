"""Files → angle records: the keyword entry points of the AoR area.

One photo or replicate photos (:func:`measure_photo`, :func:`measure_photos`: the
keyword form of :func:`demcal.aor.photos.measure_one`, used by the demo and by a
campaign's target photos; a photo that cannot be measured raises), a profile table
(:func:`read_profile_csv`) and a particle file (:func:`read_particles`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from demcal.aor.image import PhotoProfile
from demcal.aor.photofile import check_regular_file
from demcal.aor.photos import PhotoOptions, measure_one
from demcal.aor.profile import Profile
from demcal.aor.records import measure_profile, summarize
from demcal.errors import InputError

__all__ = ["measure_photo", "measure_photos", "measure_profile", "read_profile_csv",
           "read_particles", "summarize"]


def measure_photo(path, **options) -> tuple[dict, PhotoProfile, object]:
    """Measure one photo: (JSON-ready record, the photo's profile, the fit).

    ``options`` are the fields of :class:`~demcal.aor.photos.PhotoOptions`
    (``base_diameter_mm`` or ``mm_per_px``, ``per_flank``, ``threshold``, ``heap``,
    ``tilt_deg``, ``correct_tilt``, ``base_row``, ``roi``, ``flank``, ...). The record is
    :func:`~demcal.aor.photos.measure_one`'s; a photo it cannot measure is an
    :class:`InputError` with its reason.
    """
    res = measure_one(path, PhotoOptions(**options))
    if not res.ok:
        raise InputError(res.error)
    return res.record, res.photo, res.fit


def read_profile_csv(path) -> Profile:
    """A profile from a CSV/whitespace table of two columns, x and y in mm (header optional)."""
    p = check_regular_file(path, "a profile table")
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
    p = check_regular_file(path, "a .npz file")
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
