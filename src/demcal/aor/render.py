"""Particles → side-view silhouette → profile, for measuring simulated heaps.

A settled heap of spheres is seen from the side as the union of its spheres'
discs. :func:`heap_profile` returns the upper envelope of those discs on a grid
of columns ``pixel_mm`` apart — computed exactly per column,
``top(u) = max_i [h_i + sqrt(r_i^2 - (u - u_i)^2)]`` — averaged over several
azimuths, so that :func:`demcal.aor.fit.gaussian_aor` measures it exactly like a
photograph's contour.

Stray particles (fallen beside the disc, stuck in the funnel, still in flight)
are left out: only the largest cluster of touching spheres (gap below one pixel)
counts as the heap, as the largest connected component does in a photo.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from demcal.aor.fit import Profile
from demcal.errors import InputError
from demcal.resources import check_count, check_memory

#: Most sphere-column evaluations one side view may take (the sphere count times the
#: columns a sphere spans): about a minute at the machine's pace.
MAX_RASTER_WORK = 5e8

__all__ = ["heap_profile", "heap_particles", "silhouette_image", "upper_envelope",
           "plot_profile_fit"]


def _check_particles(centers, radii) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(centers, dtype=float)
    r = np.asarray(radii, dtype=float).reshape(-1)
    if c.ndim != 2 or c.shape[1] != 3:
        raise InputError(f"centers must be an (N, 3) array, got shape {c.shape}")
    if r.size == 1 and c.shape[0] > 1:
        r = np.full(c.shape[0], float(r[0]))
    if r.shape[0] != c.shape[0]:
        raise InputError(f"{c.shape[0]} centers but {r.shape[0]} radii")
    if c.shape[0] == 0:
        raise InputError("no particles to render")
    finite = np.all(np.isfinite(c), axis=1) & np.isfinite(r)
    c, r = c[finite], r[finite]           # removed particles are NaN in trajectories
    if c.shape[0] == 0:
        raise InputError("no particles to render (all positions are NaN)")
    if np.any(r <= 0):
        raise InputError("particle radii must be positive")
    return c, r


def heap_particles(centers, radii, *, base_z: float = 0.0, gap: float | None = None
                   ) -> np.ndarray:
    """Indices of the spheres that form the heap: the largest touching cluster above the base.

    Two spheres touch when the gap between their surfaces is at most ``gap`` (m;
    default a tenth of the median radius, plus any overlap). Spheres entirely
    below ``base_z`` are never part of the heap.
    """
    c, r = _check_particles(centers, radii)
    idx = np.flatnonzero(c[:, 2] + r > base_z)
    if idx.size == 0:
        raise InputError("no particles above the base plane: nothing to measure")
    if gap is None:
        gap = 0.1 * float(np.median(r))
    cc, rr = c[idx], r[idx]
    tree = cKDTree(cc)
    pairs = tree.query_pairs(2.0 * float(rr.max()) + gap, output_type="ndarray")
    if pairs.size:
        d = np.linalg.norm(cc[pairs[:, 0]] - cc[pairs[:, 1]], axis=1)
        pairs = pairs[d <= rr[pairs[:, 0]] + rr[pairs[:, 1]] + gap]
    n = idx.size
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) \
        if pairs.size else coo_matrix((n, n))
    _, labels = connected_components(g, directed=False)
    counts = np.bincount(labels)
    return idx[labels == int(np.argmax(counts))]


def upper_envelope(u_mm: np.ndarray, h_mm: np.ndarray, r_mm: np.ndarray, pixel_mm: float,
                   j_min: int, n_cols: int) -> np.ndarray:
    """Top of the union of discs (centres ``(u, h)``, radii ``r``, mm) at columns ``u = j·pixel``.

    Returns heights for ``j = j_min … j_min + n_cols - 1``; NaN where no disc covers
    the column centre.
    """
    top = np.full(n_cols, -np.inf)
    k = int(math.ceil(2.0 * float(r_mm.max()) / pixel_mm)) + 2
    j0 = np.floor((u_mm - r_mm) / pixel_mm).astype(np.int64)
    for off in range(k):      # k is a handful (sphere diameter in pixels): loop, not per sphere
        j = j0 + off
        du = j * pixel_mm - u_mm
        ok = np.abs(du) <= r_mm
        if not np.any(ok):
            continue
        val = h_mm[ok] + np.sqrt(r_mm[ok] ** 2 - du[ok] ** 2)
        np.maximum.at(top, j[ok] - j_min, val)
    top[~np.isfinite(top)] = np.nan
    return top


def _check_raster(half_cols: float, sphere_px: float, n_spheres: int, n_views: int,
                  what: str, rows: bool = False) -> None:
    """Refuse a raster whose size or work is out of reach, before allocating it.

    ``half_cols`` columns each side of the centre, spheres ``sphere_px`` pixels across,
    ``n_views`` azimuths. The columns take 8 bytes per view (and two more rows of work
    arrays); the work is the sphere count times the columns (``rows``: and the rows) a
    sphere spans, checked against :data:`MAX_RASTER_WORK`.
    """
    n_cols = 2.0 * half_cols + 3.0
    check_memory(8.0 * n_cols * (n_views + 3), what, hint="use a larger pixel")
    span = sphere_px + 2.0
    work = float(n_spheres) * span * (span if rows else 1.0) * n_views
    check_count(work, MAX_RASTER_WORK, f"{what}: sphere-pixel evaluations",
                hint="use a larger pixel")


def _project(c_mm: np.ndarray, centre_xy: np.ndarray, azimuth_deg: float) -> np.ndarray:
    """Horizontal coordinate (mm) of each centre in the side view at this azimuth."""
    a = math.radians(azimuth_deg)
    return (c_mm[:, 0] - centre_xy[0]) * math.cos(a) + (c_mm[:, 1] - centre_xy[1]) * math.sin(a)


def heap_profile(centers: np.ndarray, radii: np.ndarray, pixel_mm: float = 0.5,
                 azimuths_deg: Sequence[float] = (0, 45, 90, 135),
                 base_z: float = 0.0, *, gap: float | None = None,
                 max_z: float | None = None) -> Profile:
    """Side-view profile of a heap of spheres, averaged over azimuths.

    Parameters
    ----------
    centers : (N, 3) sphere centres (m), z up. NaN rows (removed particles) are skipped.
    radii : (N,) sphere radii (m).
    pixel_mm : column spacing of the profile (mm), the "pixel" of the virtual camera.
    azimuths_deg : viewing directions, rotated about the vertical axis through the
        heap's centroid; the profiles are averaged column by column.
    base_z : height of the base plane (m); the profile's ``y = 0``.
    gap : contact tolerance for the heap cluster (m), see :func:`heap_particles`.
    max_z : ignore spheres whose centre is above this height (m), e.g. material still
        hanging in the funnel and touching the heap.

    Returns
    -------
    Profile with ``x_mm`` centred on the heap's centroid (``x = 0``) and ``y_mm``
    the height of the silhouette's upper edge above the base (mm).
    """
    if not (pixel_mm > 0 and math.isfinite(pixel_mm)):
        raise InputError(f"pixel_mm must be positive, got {pixel_mm}")
    az = [float(a) for a in azimuths_deg]
    if not az:
        raise InputError("azimuths_deg is empty: give at least one viewing direction")
    if not all(math.isfinite(a) for a in az):
        raise InputError(f"azimuths must be finite numbers (degrees), got {az}")
    c, r = _check_particles(centers, radii)
    if max_z is not None:
        low = c[:, 2] <= max_z
        c, r = c[low], r[low]
        if c.shape[0] == 0:
            raise InputError(f"no particles below max_z = {max_z} m")
    keep = heap_particles(c, r, base_z=base_z, gap=gap)
    c_mm, r_mm = c[keep] * 1e3, r[keep] * 1e3
    h_mm = c_mm[:, 2] - base_z * 1e3
    centre_xy = c_mm[:, :2].mean(axis=0)
    reach = float(np.max(np.hypot(c_mm[:, 0] - centre_xy[0], c_mm[:, 1] - centre_xy[1]) + r_mm))
    _check_raster(reach / pixel_mm, 2.0 * float(r_mm.max()) / pixel_mm, r_mm.size, len(az),
                  f"a side view at {pixel_mm:g} mm per column")
    j_min = -int(math.ceil(reach / pixel_mm)) - 1
    n_cols = 2 * (-j_min) + 1
    tops = np.empty((len(az), n_cols))
    for i, a in enumerate(az):
        tops[i] = upper_envelope(_project(c_mm, centre_xy, a), h_mm, r_mm, pixel_mm, j_min,
                                 n_cols)
    covered = np.isfinite(tops)
    # Where a view sees no particle the silhouette is at the base (height 0).
    mean = np.where(covered, np.clip(tops, 0.0, None), 0.0).mean(axis=0)
    any_cov = np.flatnonzero(covered.any(axis=0))
    if any_cov.size < 2:
        raise InputError("the heap is narrower than two pixels: use a smaller pixel_mm")
    lo, hi = any_cov[0], any_cov[-1] + 1
    x = (np.arange(j_min, j_min + n_cols) * pixel_mm)[lo:hi]
    return Profile(x_mm=x, y_mm=mean[lo:hi])


def silhouette_image(centers: np.ndarray, radii: np.ndarray, *, mm_per_px: float,
                     azimuth_deg: float = 0.0, base_z: float = 0.0, margin_px: int = 20,
                     heap_only: bool = False) -> tuple[np.ndarray, dict]:
    """Binary side-view silhouette of spheres (True = particle), row 0 at the top.

    Pixel ``(row, col)`` is the square centred at horizontal position
    ``(col - col0) · mm_per_px`` and height ``(row0 - row + 1/2) · mm_per_px`` above
    the base (a pixel is set when its centre lies in a disc), so that the column grid
    matches :func:`heap_profile`'s for the same pixel size. Returns the image and ``{"col0", "row0", "mm_per_px"}``. The
    projection axis passes through the centroid of the heap cluster.
    """
    if not (mm_per_px > 0):
        raise InputError(f"mm_per_px must be positive, got {mm_per_px}")
    c, r = _check_particles(centers, radii)
    keep = heap_particles(c, r, base_z=base_z)
    c_mm_all, r_mm_all = c * 1e3, r * 1e3
    centre_xy = c_mm_all[keep, :2].mean(axis=0)
    if heap_only:
        c_mm_all, r_mm_all = c_mm_all[keep], r_mm_all[keep]
    above = c_mm_all[:, 2] + r_mm_all > base_z * 1e3
    c_mm, r_mm = c_mm_all[above], r_mm_all[above]
    u = _project(c_mm, centre_xy, azimuth_deg) / mm_per_px
    h = (c_mm[:, 2] - base_z * 1e3) / mm_per_px
    rp = r_mm / mm_per_px
    half_w, tall = float(np.max(np.abs(u) + rp)), float(np.max(h + rp))
    check_memory((tall + 2 * margin_px + 1) * (2 * half_w + 2 * margin_px + 1),
                 f"a silhouette at {mm_per_px:g} mm per pixel", hint="use a larger pixel")
    _check_raster(half_w, 2 * float(rp.max()), rp.size, 1,
                  f"a silhouette at {mm_per_px:g} mm per pixel", rows=True)
    col0 = int(math.ceil(half_w)) + margin_px
    row0 = int(math.ceil(tall)) + margin_px
    shape = (row0 + margin_px + 1, 2 * col0 + 1)
    img = np.zeros(shape, dtype=bool)
    k = int(math.ceil(2 * rp.max())) + 2
    off = np.arange(k)
    for s in range(0, u.size, 4096):   # chunks bound the memory of the k×k pixel boxes
        us, hs, rs = u[s:s + 4096], h[s:s + 4096], rp[s:s + 4096]
        cj = np.floor(us - rs).astype(np.int64)[:, None, None] + off[None, None, :]
        ci = np.floor(hs - rs).astype(np.int64)[:, None, None] + off[None, :, None]
        inside = (cj - us[:, None, None]) ** 2 + (ci + 0.5 - hs[:, None, None]) ** 2 <= \
            (rs ** 2)[:, None, None]
        ci_b, cj_b = np.broadcast_arrays(ci, cj)
        rows = row0 - ci_b[inside]
        cols = col0 + cj_b[inside]
        ok = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
        img[rows[ok], cols[ok]] = True
    # Row `row0 - i` covers heights [i, i + 1) px above the base (its centre at i + 1/2),
    # so the base plane is the lower edge of row `row0`; nothing is drawn below it.
    return img, {"col0": col0, "row0": row0, "mm_per_px": float(mm_per_px)}


def plot_profile_fit(profile, fit, path, title: str | None = None) -> None:
    """Write a PNG of the profile, its Gaussian fit, inflection points, tangents and angles.

    See :func:`demcal.aor.plot.plot_profile_fit` (imported on first use: matplotlib is slow
    to import and most measurements draw nothing).
    """
    from demcal.aor.plot import plot_profile_fit as _plot

    _plot(profile, fit, path, title=title)
