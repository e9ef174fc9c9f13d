"""Photo → silhouette → upper contour (mm): the heap's profile from a side-view photograph.

Steps (design §5): read (PNG/JPEG/TIFF, 8 or 16 bit, grey or colour) → grey →
threshold (Otsu, or a given value), heap dark-on-light or light-on-dark detected
from the image border → largest connected component (4-connected), holes filled,
specks dropped → upper contour (top edge of the top-most heap pixel per column)
→ base line (a robust straight-line fit through the bottom edge of the heap, or
given) → tilt correction (contour rotated so the base is horizontal) → scale
from the visible base width or a given mm/px.

Pixel convention: pixel centres at integer (col, row), row down. The heap's top
edge in a column is the upper edge of its top-most pixel (``row - 1/2``), the
base the lower edge of its bottom-most pixels (``row + 1/2``), which makes the
half-coverage threshold of an edge pixel unbiased.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from demcal.aor.fit import Profile
from demcal.errors import InputError

__all__ = ["PhotoProfile", "read_image", "to_gray", "to_gray_u8", "photo_profile", "image_profile",
           "otsu_threshold"]

#: A heap must cover at least this fraction of the image ...
MIN_AREA_FRACTION = 0.002
#: ... span at least this fraction of its width ...
MIN_WIDTH_FRACTION = 0.05
#: ... and be solid: area / sum over columns of (bottom - top + 1) at least this.
MIN_SOLIDITY = 0.85
_PREVIEW_MAX = 1400


@dataclass(frozen=True)
class PhotoProfile:
    """A photo's heap profile with what it took to get it.

    ``tilt_deg`` is the angle of the detected base line from the image horizontal
    (positive when it rises to the right, as displayed), i.e. the rotation that
    was corrected. ``base_px`` is the base line's point under ``x = 0`` in image
    coordinates (col, row); ``mm_per_px`` the scale.
    """

    path: str
    profile: Profile
    tilt_deg: float
    mm_per_px: float
    threshold: float
    heap_is_dark: bool
    shape: tuple[int, int]
    base_width_px: float
    height_px: float
    base_px: tuple[float, float]
    u_mid_px: float
    preview: np.ndarray
    preview_extent: tuple[float, float, float, float]

    def mm_to_px(self, x_mm, y_mm) -> tuple[np.ndarray, np.ndarray]:
        """Image coordinates (col, row) of profile points given in mm."""
        t = math.radians(-self.tilt_deg)          # base direction in (col, row), row down
        e = np.array([math.cos(t), math.sin(t)])
        n = np.array([math.sin(t), -math.cos(t)])  # "up", perpendicular to the base
        u = np.asarray(x_mm, float) / self.mm_per_px
        v = np.asarray(y_mm, float) / self.mm_per_px
        c = self.base_px[0] + u * e[0] + v * n[0]
        r = self.base_px[1] + u * e[1] + v * n[1]
        return c, r


def read_image(path) -> np.ndarray:
    """Read a PNG/JPEG/TIFF (or any format imageio reads) as an array; one-line errors."""
    import imageio.v3 as iio

    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file")
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not an image")
    try:
        with open(p, "rb"):
            pass
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        with warnings.catch_warnings():       # imageio's plugin probing warns on non-images
            warnings.simplefilter("ignore")
            try:
                # Pillow first, honouring the EXIF orientation of camera JPEGs
                img = iio.imread(p, plugin="pillow", rotate=True)
            except Exception:
                img = iio.imread(p)           # e.g. 16-bit colour TIFF via tifffile
    except Exception:  # imageio raises many types for undecodable data
        raise InputError(f"{p}: not an image or unreadable (cannot decode it as PNG, JPEG, "
                         "TIFF or another image format)") from None
    img = np.asarray(img)
    if img.ndim == 4:             # multi-page TIFF / animation: first frame
        img = img[0]
    if img.ndim == 3 and img.shape[0] in (3, 4) and img.shape[-1] not in (3, 4):
        img = np.moveaxis(img, 0, -1)
    if img.ndim not in (2, 3) or min(img.shape[:2]) < 8:
        raise InputError(f"{p}: not a usable image (shape {img.shape})")
    return img


def _full_scale(img: np.ndarray) -> float:
    if img.dtype == np.uint8:
        return 255.0
    if img.dtype == np.uint16:
        return 65535.0
    if np.issubdtype(img.dtype, np.integer):
        return float(np.iinfo(img.dtype).max)
    if img.dtype == bool:
        return 1.0
    m = float(np.nanmax(img)) if img.size else 1.0
    return 1.0 if m <= 1.0 else m


def to_gray(img: np.ndarray) -> np.ndarray:
    """Grey level in [0, 1] (float32): Rec. 601 luma for colour, alpha dropped."""
    scale = _full_scale(img)
    if img.ndim == 3:
        if img.shape[2] >= 3:
            g = (0.299 * img[..., 0].astype(np.float32) + 0.587 * img[..., 1]
                 + 0.114 * img[..., 2])
        else:
            g = img[..., 0].astype(np.float32)
    else:
        g = img.astype(np.float32)
    g *= np.float32(1.0 / scale)
    if not np.all(np.isfinite(g[:: max(1, g.shape[0] // 64), :: max(1, g.shape[1] // 64)])):
        g = np.nan_to_num(g)
    return g


def to_gray_u8(img: np.ndarray) -> np.ndarray:
    """8-bit luma of an 8-bit image, in integer arithmetic (about 4x faster than float)."""
    if img.ndim == 2:
        return img
    if img.shape[2] < 3:
        return np.ascontiguousarray(img[..., 0])
    # Rec. 601 weights in 1/256: 77, 150, 29 (sum 256), rounded.
    g = img[..., 0].astype(np.uint16) * np.uint16(77)
    g += img[..., 1].astype(np.uint16) * np.uint16(150)
    g += img[..., 2].astype(np.uint16) * np.uint16(29)
    g += np.uint16(128)
    return (g >> np.uint16(8)).astype(np.uint8)


def otsu_threshold(sample: np.ndarray, nbins: int = 256) -> float:
    """Otsu's threshold (between-class variance maximum) of grey values in [0, 1]."""
    hist, edges = np.histogram(sample, bins=nbins, range=(0.0, 1.0))
    hist = hist.astype(float)
    centres = 0.5 * (edges[:-1] + edges[1:])
    w0 = np.cumsum(hist)
    w1 = w0[-1] - w0
    m0 = np.cumsum(hist * centres)
    mu_t = m0[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        between = (mu_t * w0 / w0[-1] - m0) ** 2 / (w0 * w1 / w0[-1])
    between[~np.isfinite(between)] = -1.0
    k = int(np.argmax(between[:-1]))
    return float(edges[k + 1])


def _subsample(g: np.ndarray, target: int = 1_000_000) -> np.ndarray:
    step = max(1, int(math.sqrt(g.size / target)))
    return g[::step, ::step]


def _largest_component(mask: np.ndarray) -> tuple[np.ndarray, tuple[slice, slice]]:
    """The largest 4-connected component of ``mask``, cropped to its bounding box, holes filled."""
    labels, n = ndimage.label(mask)
    if n == 0:
        raise InputError("no heap found: nothing stands out from the background")
    # Count pixels only for regions whose bounding box could hold the largest one
    # (a full bincount of a 12-MP label image costs more than the labelling).
    boxes = ndimage.find_objects(labels)
    box_area = np.array([(b[0].stop - b[0].start) * (b[1].stop - b[1].start) for b in boxes])
    best_k, best_n = 0, -1
    for i in np.argsort(box_area)[::-1]:
        if box_area[i] <= best_n:
            break                      # no smaller box can hold more pixels
        cnt = int(np.count_nonzero(labels[boxes[i]] == i + 1))
        if cnt > best_n:
            best_k, best_n = int(i) + 1, cnt
    k = best_k
    sl = boxes[k - 1]
    comp = labels[sl] == k
    # Fill holes: background regions of the crop that do not touch its border.
    bg, nb = ndimage.label(~comp)
    if nb:
        outside = np.zeros(nb + 1, dtype=bool)
        outside[0] = True                     # label 0 is the component itself
        outside[np.concatenate([bg[0], bg[-1], bg[:, 0], bg[:, -1]])] = True
        comp |= ~outside[bg]
    return comp, sl


def _robust_line(c: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """Line r = a + b c through points, refitted without outliers (residual > 3 MAD, > 1.5 px)."""
    keep = np.ones(c.size, bool)
    a = b = 0.0
    for _ in range(5):
        b, a = np.polyfit(c[keep], r[keep], 1)
        res = r - (a + b * c)
        mad = float(np.median(np.abs(res[keep] - np.median(res[keep]))))
        new = np.abs(res) <= max(1.5, 3.0 * 1.4826 * mad)
        if new.sum() < 10 or np.array_equal(new, keep):
            break
        keep = new
    return float(a), float(b)


def image_profile(gray: np.ndarray, *, base_diameter_mm: float | None = None,
                  mm_per_px: float | None = None, threshold: float | None = None,
                  heap: str = "auto", tilt_deg: float | None = None,
                  base_row: float | None = None, correct_tilt: bool = True,
                  source: str = "image", preview: np.ndarray | None = None) -> PhotoProfile:
    """Profile of the heap in a grey image (uint8, or float in [0, 1]); see :func:`photo_profile`.

    ``threshold`` is a fraction of full scale (0-1) here.
    """
    if (base_diameter_mm is None) == (mm_per_px is None):
        raise InputError("give exactly one scale: --base-diameter-mm or --mm-per-px")
    for name, v in (("base diameter", base_diameter_mm), ("mm per px", mm_per_px)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v}")
    if heap not in ("auto", "dark", "light"):
        raise InputError(f"heap must be 'auto', 'dark' or 'light', got {heap!r}")
    h, w = gray.shape
    full = 255.0 if gray.dtype == np.uint8 else 1.0     # grey units of the array
    sample = _subsample(gray).astype(np.float32) / np.float32(full)
    lo, hi = np.percentile(sample, [0.5, 99.5])
    if hi - lo < 0.04:
        raise InputError(f"{source}: no heap found: the image is uniform (blank or all one tone)")
    t = otsu_threshold(sample) if threshold is None else float(threshold)
    if not (0.0 < t < 1.0):
        raise InputError(f"{source}: threshold outside the image's grey range")

    if heap == "auto":
        # The background fills the image border (the heap rarely touches the top or sides).
        border = np.concatenate([gray[0, :], gray[: 2 * h // 3, 0], gray[: 2 * h // 3, -1]])
        heap_is_dark = bool(np.mean(border < t * full) < 0.5)
    else:
        heap_is_dark = heap == "dark"
    mask = gray < t * full if heap_is_dark else gray > t * full

    comp, (rs, cs) = _largest_component(mask)
    area = int(comp.sum())
    cols_any = comp.any(axis=0)
    top = np.argmax(comp, axis=0)
    bottom = comp.shape[0] - 1 - np.argmax(comp[::-1], axis=0)
    span = np.where(cols_any, bottom - top + 1, 0)
    width = int(cols_any.sum())
    solidity = area / max(1, int(span.sum()))
    if (area < MIN_AREA_FRACTION * h * w or width < MIN_WIDTH_FRACTION * w
            or solidity < MIN_SOLIDITY):
        raise InputError(
            f"{source}: no heap found (largest region: {area} px, {width} px wide, "
            f"solidity {solidity:.2f}; is it blank or noise only?)")
    if rs.start == 0 and rs.stop == h and cs.start == 0 and cs.stop == w:
        raise InputError(f"{source}: no heap found: the foreground fills the whole image "
                         "(set --threshold, or the heap's tone)")

    if base_diameter_mm is not None and (cs.start == 0 or cs.stop == w):
        side = "left" if cs.start == 0 else "right"
        raise InputError(f"{source}: the heap runs off the image's {side} edge, so its base "
                         "width is not visible: use --mm-per-px")
    col = np.flatnonzero(cols_any).astype(float) + cs.start
    top_row = top[cols_any].astype(float) + rs.start - 0.5     # upper edge of the top pixel
    bot_row = bottom[cols_any].astype(float) + rs.start + 0.5  # lower edge of the bottom pixel

    # Base line: a straight fit through the heap's bottom edge over its central 80 %,
    # where it rests on the disc (the feet may be ragged).
    n = col.size
    if n < 3:
        raise InputError(f"{source}: profile too short to fit: {n} columns")
    inner = slice(int(0.1 * n), max(int(0.9 * n), int(0.1 * n) + 2))
    # Slope: given tilt, none (no correction, or a given horizontal base row), or measured.
    if tilt_deg is not None:
        b = -math.tan(math.radians(tilt_deg))
    elif not correct_tilt or base_row is not None:
        b = 0.0
    else:
        a, b = _robust_line(col[inner], bot_row[inner])
    if base_row is not None:
        # the given row is the base line's height under the heap's centre column
        a = float(base_row) - b * 0.5 * (col[0] + col[-1])
    elif tilt_deg is not None or not correct_tilt:
        a = float(np.median(bot_row[inner] - b * col[inner]))
    theta = math.atan(b)                     # base direction in (col, row) coordinates
    e = (math.cos(theta), math.sin(theta))
    nrm = (math.sin(theta), -math.cos(theta))
    # Rotate the top-edge points into the base frame: u along the base, v above it.
    dc, dr = col, top_row - a
    u = dc * e[0] + dr * e[1]
    v = dc * nrm[0] + dr * nrm[1]
    # Resample on a 1-px grid in u, keeping the highest point per bin (the upper contour).
    ib = np.round(u - u.min()).astype(np.int64)
    vb = np.full(ib.max() + 1, -np.inf)
    np.maximum.at(vb, ib, v)
    ok = np.isfinite(vb)
    ub = np.flatnonzero(ok).astype(float) + u.min()
    vb = np.clip(vb[ok], 0.0, None)
    width_px = float(ub[-1] - ub[0] + 1.0)
    u_mid = 0.5 * (ub[0] + ub[-1])
    scale = float(mm_per_px) if mm_per_px is not None else float(base_diameter_mm) / width_px
    profile = Profile(x_mm=(ub - u_mid) * scale, y_mm=vb * scale)

    # Base point under x = 0, in image coordinates.
    base_px = (u_mid * e[0], a + u_mid * e[1])
    if preview is None:
        preview = gray
    f = max(1, int(math.ceil(max(h, w) / _PREVIEW_MAX)))
    pv = np.ascontiguousarray(preview[::f, ::f])
    extent = (-0.5, pv.shape[1] * f - 0.5, pv.shape[0] * f - 0.5, -0.5)
    return PhotoProfile(path=source, profile=profile, tilt_deg=-math.degrees(theta),
                        mm_per_px=scale, threshold=t, heap_is_dark=heap_is_dark,
                        shape=(h, w), base_width_px=width_px, height_px=float(vb.max()),
                        base_px=base_px, u_mid_px=u_mid, preview=pv,
                        preview_extent=extent)


def photo_profile(path, *, base_diameter_mm: float | None = None,
                  mm_per_px: float | None = None, threshold: float | None = None,
                  heap: str = "auto", tilt_deg: float | None = None,
                  base_row: float | None = None, correct_tilt: bool = True) -> PhotoProfile:
    """Profile (mm, base at y = 0) of the heap in a side-view photograph.

    Parameters
    ----------
    path : PNG, JPEG or TIFF file.
    base_diameter_mm, mm_per_px : the scale — exactly one: the visible base width of
        the heap in mm (the disc diameter when the heap covers it), or mm per pixel.
    threshold : grey threshold in the image's own units (0-255 for 8-bit, 0-65535 for
        16-bit); default Otsu's.
    heap : "auto" (detect from the border which tone is background), "dark" or "light".
    tilt_deg : the base line's known tilt (degrees, positive rising to the right);
        default: measured from the heap's bottom edge.
    base_row : the base line's image row (horizontal base), instead of measuring it.
    correct_tilt : set False to keep the image's horizontal as the base direction.
    """
    img = read_image(path)
    gray = to_gray_u8(img) if img.dtype == np.uint8 else to_gray(img)
    if threshold is not None:
        threshold = float(threshold) / _full_scale(img)
    if img.ndim == 3 and img.shape[2] >= 3 and img.dtype == np.uint8:
        preview = img[..., :3]
    else:
        preview = gray
    return image_profile(gray, base_diameter_mm=base_diameter_mm, mm_per_px=mm_per_px,
                         threshold=threshold, heap=heap, tilt_deg=tilt_deg, base_row=base_row,
                         correct_tilt=correct_tilt, source=str(path), preview=preview)
