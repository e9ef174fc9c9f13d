"""Photo → silhouette → upper contour (mm): the heap's profile from a side-view photograph.

Steps (design §5): read (PNG/JPEG/TIFF, 8 or 16 bit, grey or colour; CMYK converted;
the header's size checked before decoding) → optional region of interest (``roi``;
all coordinates reported stay those of the original photo) → segmentation
(:mod:`demcal.aor.segment`: Otsu on grey, or a colour background model, chosen by
how plausible a heap the mask is) → largest connected component (4-connected),
holes filled, specks dropped → upper contour (top edge of the top-most heap pixel
per column) → base line (a robust straight-line fit through the bottom edge of the
heap, or given) → tilt correction (contour rotated so the base is horizontal) →
scale from the visible base width or a given mm/px → which flank(s) it shows (a
half heap against a wall has one) → warnings about a doubtful mask.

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

__all__ = ["PhotoProfile", "PhotoDiagnostics", "read_image", "to_gray", "to_gray_u8",
           "photo_profile", "image_profile", "otsu_threshold", "check_roi", "MAX_PIXELS"]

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
    coordinates (col, row); ``mm_per_px`` the scale. ``flank`` is the flank or flanks
    the profile shows (``both``, ``left``, ``right``) and ``flank_reason`` how that was
    decided; ``roi`` the region measured (original pixels, or None for all);
    ``segmentation`` the method whose mask was used and ``segmentation_tried`` the
    verdicts of ``auto``'s trials; ``warnings`` what makes the mask doubtful;
    ``mask`` a preview-sized copy of the mask, placed by ``mask_extent``.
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
    flank: str = "both"
    flank_reason: str = ""
    detected_flank: str = "both"
    roi: tuple[int, int, int, int] | None = None
    segmentation: str = "gray"
    segmentation_tried: tuple = ()
    warnings: tuple[str, ...] = ()
    mask: np.ndarray | None = None
    mask_extent: tuple[float, float, float, float] | None = None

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


#: Largest photo accepted (pixels); checked from the file's header before decoding.
MAX_PIXELS = 150_000_000


def _header_size(p: Path) -> tuple[int, int] | None:
    """(width, height) from the file's header without decoding it, or None if unknown."""
    from PIL import Image

    try:
        with Image.open(p) as im:
            return im.size
    except Image.DecompressionBombError:
        return (MAX_PIXELS + 1, 1)
    except Exception:
        pass
    try:
        import imageio.v3 as iio

        with warnings.catch_warnings():       # plugin probing warns on non-images
            warnings.simplefilter("ignore")
            props = iio.improps(p)
        if len(props.shape) >= 2:
            return int(props.shape[1]), int(props.shape[0])
    except Exception:
        pass
    return None


def _pil_array(p: Path) -> np.ndarray:
    """Decode with Pillow: EXIF orientation applied; CMYK (and palette) converted to RGB."""
    from PIL import Image, ImageOps

    with Image.open(p) as im:
        im.load()
        ImageOps.exif_transpose(im, in_place=True)    # no copy when there is nothing to turn
        if im.mode == "CMYK":
            # Pillow undoes the inversion of Adobe CMYK JPEGs; its conversion gives RGB
            # with the right polarity (a raw 4-channel array would read as inverted RGBA).
            im = im.convert("RGB")
        elif im.mode in ("P", "PA"):
            im = im.convert("RGBA")
        elif im.mode == "1":
            im = im.convert("L")
        elif im.mode in ("YCbCr", "LAB", "HSV"):
            im = im.convert("RGB")
        return np.asarray(im)


def read_image(path) -> np.ndarray:
    """Read a PNG/JPEG/TIFF (or any format imageio reads) as an array; one-line errors.

    A directory, an unreadable file, a non-image and an image larger than
    :data:`MAX_PIXELS` (read from its header, before decoding: no decompression
    bombs) are :class:`InputError`. CMYK JPEGs are converted to RGB.
    """
    import imageio.v3 as iio

    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not an image")
    if not p.exists():
        raise InputError(f"{p}: no such file")
    try:
        with open(p, "rb"):
            pass
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    size = _header_size(p)
    if size is not None and size[0] * size[1] > MAX_PIXELS:
        dims = f"{size[0]}×{size[1]} px" if size[1] > 1 else "its header says"
        raise InputError(f"{p}: image too large ({dims}; at most {MAX_PIXELS / 1e6:.0f} "
                         "megapixels are read)")
    try:
        with warnings.catch_warnings():       # imageio's plugin probing warns on non-images
            warnings.simplefilter("ignore")
            try:
                img = _pil_array(p)
                if img.dtype == object or img.ndim < 2:
                    raise ValueError("unsupported mode")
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
    """Line r = a + b c through points, refitted without outliers (residual > 3 MAD, > 1.5 px).

    Residuals are taken about their median, so that a block of far outliers (a post
    under the disc joined to the mask) that drags the first fit off is still rejected.
    """
    keep = np.ones(c.size, bool)
    a = b = 0.0
    for _ in range(8):
        b, a = np.polyfit(c[keep], r[keep], 1)
        res = r - (a + b * c)
        med = float(np.median(res[keep]))
        mad = float(np.median(np.abs(res[keep] - med)))
        new = np.abs(res - med) <= max(1.5, 3.0 * 1.4826 * mad)
        if new.sum() < 10 or np.array_equal(new, keep):
            break
        keep = new
    return float(a), float(b)


@dataclass
class PhotoDiagnostics:
    """What a measurement of a photo got, as far as it went: for the plot of a failure.

    Filled stage by stage by :func:`photo_profile`; all image coordinates are those
    of the original photo (col, row). ``mask`` is a preview-sized copy of the
    segmentation's mask over the ROI, placed by ``mask_extent``.
    """

    path: str = ""
    shape: tuple[int, int] | None = None
    preview: np.ndarray | None = None
    preview_extent: tuple[float, float, float, float] | None = None
    roi: tuple[int, int, int, int] | None = None
    segmentation: str | None = None
    mask: np.ndarray | None = None
    mask_extent: tuple[float, float, float, float] | None = None
    contour_px: tuple[np.ndarray, np.ndarray] | None = None


FLANKS = ("both", "left", "right", "auto")
#: ``flank="auto"``: a half heap when the crest is this close to one end of the profile
#: (fraction of its width) ...
HALF_CREST_FRACTION = 0.05
#: ... and the profile at that end still stands this high (fraction of the crest): a wall.
HALF_WALL_HEIGHT = 0.5


def check_roi(roi, shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """Check a region of interest ``(x0, y0, x1, y1)`` (pixels; x1, y1 exclusive) in ``shape``."""
    if roi is None:
        return None
    try:
        x0, y0, x1, y1 = (int(v) for v in roi)
    except (TypeError, ValueError):
        raise InputError(f"--roi must be four integers X0,Y0,X1,Y1, got {roi!r}") from None
    h, w = shape
    if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
        raise InputError(f"--roi {x0},{y0},{x1},{y1} is not a box inside the {w}×{h} image "
                         "(need 0 <= X0 < X1 <= width, 0 <= Y0 < Y1 <= height)")
    if x1 - x0 < 16 or y1 - y0 < 16:
        raise InputError(f"--roi {x0},{y0},{x1},{y1} is too small (at least 16×16 px)")
    return x0, y0, x1, y1


def _preview_factor(shape: tuple[int, int]) -> int:
    return max(1, int(math.ceil(max(shape) / _PREVIEW_MAX)))


def _detect_flank(vb: np.ndarray, ub_col_end: tuple[bool, bool]) -> tuple[str, str]:
    """Which flank(s) a profile shows: ("both"|"left"|"right", why), for ``flank="auto"``.

    A half heap has its crest at one end, where a wall (or the ROI's edge) cuts it:
    crest within :data:`HALF_CREST_FRACTION` of the width from that end, and the end
    column at least :data:`HALF_WALL_HEIGHT` of the crest high.
    """
    n = vb.size
    crest = float(vb.max())
    k = int(np.argmax(vb))
    near = max(1, int(HALF_CREST_FRACTION * n))
    for end, idx, flank in (("left", 0, "right"), ("right", n - 1, "left")):
        if abs(k - idx) <= near and vb[idx] >= HALF_WALL_HEIGHT * crest:
            at_edge = ub_col_end[0] if end == "left" else ub_col_end[1]
            where = f"the region's {end} edge" if at_edge else f"a vertical wall on the {end}"
            return flank, f"its crest meets {where}"
    return "both", "both flanks present"


def image_profile(gray: np.ndarray, *, base_diameter_mm: float | None = None,
                  mm_per_px: float | None = None, threshold: float | None = None,
                  heap: str = "auto", tilt_deg: float | None = None,
                  base_row: float | None = None, correct_tilt: bool = True,
                  source: str = "image", preview: np.ndarray | None = None,
                  rgb: np.ndarray | None = None, roi=None, flank: str = "both",
                  segmentation: str = "gray", background_xy: tuple[float, float] | None = None,
                  diagnostics: PhotoDiagnostics | None = None) -> PhotoProfile:
    """Profile of the heap in a grey image (uint8, or float in [0, 1]); see :func:`photo_profile`.

    ``threshold`` is a fraction of full scale (0-1) here. ``rgb`` is the colour image
    (same size) that the ``background`` segmentation needs. The default
    ``segmentation="gray"`` keeps this function's historic behaviour;
    :func:`photo_profile` defaults to ``"auto"``.
    """
    from demcal.aor.segment import segment

    if (base_diameter_mm is None) == (mm_per_px is None):
        raise InputError("give exactly one scale: --base-diameter-mm or --mm-per-px")
    for name, v in (("base diameter", base_diameter_mm), ("mm per px", mm_per_px)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v}")
    for name, v in (("tilt", tilt_deg), ("base row", base_row), ("threshold", threshold)):
        if v is not None and not math.isfinite(v):
            raise InputError(f"{name} must be finite, got {v}")
    if heap not in ("auto", "dark", "light"):
        raise InputError(f"heap must be 'auto', 'dark' or 'light', got {heap!r}")
    if flank not in FLANKS:
        raise InputError(f"flank must be one of {', '.join(FLANKS)}; got {flank!r}")
    H, W = gray.shape
    diag = diagnostics if diagnostics is not None else PhotoDiagnostics()
    if preview is None:
        preview = gray
    f = _preview_factor((H, W))
    pv = np.ascontiguousarray(preview[::f, ::f])
    extent = (-0.5, pv.shape[1] * f - 0.5, pv.shape[0] * f - 0.5, -0.5)
    diag.path, diag.shape, diag.preview, diag.preview_extent = source, (H, W), pv, extent
    box = check_roi(roi, (H, W))
    diag.roi = box
    x0, y0, x1, y1 = box if box is not None else (0, 0, W, H)
    g = gray[y0:y1, x0:x1]
    c_img = rgb[y0:y1, x0:x1] if rgb is not None else None
    bg_rc = None
    if background_xy is not None:
        bx, by = background_xy
        if not (math.isfinite(bx) and math.isfinite(by)):
            raise InputError(f"--background must be finite pixel coordinates, got {background_xy}")
        bg_rc = (by - y0, bx - x0)
    h, w = g.shape
    try:
        seg = segment(g, c_img, method=segmentation, threshold=threshold, heap=heap,
                      background_rc=bg_rc)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    diag.segmentation = seg.method
    diag.mask = np.ascontiguousarray(seg.mask[::f, ::f])
    diag.mask_extent = (x0 - 0.5, x0 + diag.mask.shape[1] * f - 0.5,
                        y0 + diag.mask.shape[0] * f - 0.5, y0 - 0.5)
    mask = seg.mask

    comp, (rs, cs) = _largest_component(mask)
    area = int(comp.sum())
    cols_any = comp.any(axis=0)
    top = np.argmax(comp, axis=0)
    bottom = comp.shape[0] - 1 - np.argmax(comp[::-1], axis=0)
    span = np.where(cols_any, bottom - top + 1, 0)
    width = int(cols_any.sum())
    solidity = area / max(1, int(span.sum()))
    # Not solid and small is noise; not solid but large is a heap with things joined to it
    # (a stand, a funnel): measured, with a warning below.
    if (area < MIN_AREA_FRACTION * h * w or width < MIN_WIDTH_FRACTION * w
            or solidity < 0.5 or (solidity < MIN_SOLIDITY and area < 0.05 * h * w)):
        raise InputError(
            f"{source}: no heap found (largest region: {area} px, {width} px wide, "
            f"solidity {solidity:.2f}; is it blank or noise only?)")
    if rs.start == 0 and rs.stop == h and cs.start == 0 and cs.stop == w:
        raise InputError(f"{source}: no heap found: the foreground fills the whole "
                         + ("region of interest" if box else "image")
                         + " (set --roi, --threshold, or the heap's tone)")
    # Overhangs: background between a column's top edge and its bottom (holes are filled).
    # Gaps under 5 % of the heap's height are grain texture at the edges, not overhangs.
    gaps = (span - comp.sum(axis=0))[cols_any]
    n_overhang = int(np.count_nonzero(gaps > max(3.0, 0.05 * comp.shape[0])))

    col = np.flatnonzero(cols_any).astype(float) + cs.start + x0
    top_row = top[cols_any].astype(float) + rs.start + y0 - 0.5   # upper edge of the top pixel
    bot_row = bottom[cols_any].astype(float) + rs.start + y0 + 0.5  # lower edge of the bottom
    diag.contour_px = (col, top_row)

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

    at_edge = (cs.start == 0, cs.stop == w)
    detected, why = _detect_flank(vb, at_edge)
    if flank == "auto":
        flank_used = detected
        flank_reason = (why if detected == "both"
                        else f"half heap detected: {why}; {detected} flank measured")
    else:
        flank_used, flank_reason = flank, f"{flank} flank{'s' if flank == 'both' else ''} given"
    # The wall side of a half heap meets the edge by nature; the toe side must show its foot.
    wall = {"left": "right", "right": "left"}.get(flank_used)
    if base_diameter_mm is not None:
        for side, hit in (("left", at_edge[0]), ("right", at_edge[1])):
            if hit and side != wall:
                raise InputError(f"{source}: the heap runs off the "
                                 + ("region's" if box else "image's")
                                 + f" {side} edge, so its base width is not visible: "
                                 "use --mm-per-px")
    scale = float(mm_per_px) if mm_per_px is not None else float(base_diameter_mm) / width_px
    profile = Profile(x_mm=(ub - u_mid) * scale, y_mm=vb * scale)

    warns = []
    region = "region of interest" if box else "image"
    if not seg.plausible:
        warns.append(f"no segmentation gave a plausible heap mask ({seg.method}: {seg.reason})")
    if solidity < MIN_SOLIDITY:
        warns.append(f"the mask is not solid (solidity {solidity:.2f}): other objects are "
                     "joined to the heap; set --roi")
    if rs.start == 0:
        warns.append(f"the heap mask touches the top of the {region} (is it cut off, or joined "
                     "to the funnel or stand? set --roi)")
    for side, hit in (("left", at_edge[0]), ("right", at_edge[1])):
        if hit and side != wall:
            warns.append(f"the heap mask touches the {side} side of the {region}")
    if flank == "both" and detected != "both":
        warns.append(f"this looks like a half heap ({why}): use --flank {detected} or "
                     "--flank auto")
    if n_overhang > max(2, 0.01 * width):
        warns.append(f"the contour has overhangs ({n_overhang} columns with background under "
                     "the top edge): the upper contour may not be the heap's surface")

    # Base point under x = 0, in image coordinates.
    base_px = (u_mid * e[0], a + u_mid * e[1])
    return PhotoProfile(path=source, profile=profile, tilt_deg=-math.degrees(theta),
                        mm_per_px=scale, threshold=seg.threshold, heap_is_dark=seg.heap_is_dark,
                        shape=(H, W), base_width_px=width_px, height_px=float(vb.max()),
                        base_px=base_px, u_mid_px=u_mid, preview=pv,
                        preview_extent=extent, flank=flank_used, flank_reason=flank_reason,
                        detected_flank=detected,
                        roi=box, segmentation=seg.method, segmentation_tried=seg.tried,
                        warnings=tuple(warns), mask=diag.mask, mask_extent=diag.mask_extent)


def photo_profile(path, *, base_diameter_mm: float | None = None,
                  mm_per_px: float | None = None, threshold: float | None = None,
                  heap: str = "auto", tilt_deg: float | None = None,
                  base_row: float | None = None, correct_tilt: bool = True, roi=None,
                  flank: str = "both", segmentation: str = "auto",
                  background_xy: tuple[float, float] | None = None,
                  diagnostics: PhotoDiagnostics | None = None) -> PhotoProfile:
    """Profile (mm, base at y = 0) of the heap in a side-view photograph.

    Parameters
    ----------
    path : PNG, JPEG or TIFF file.
    base_diameter_mm, mm_per_px : the scale — exactly one: the visible base width of
        the heap in mm (the disc diameter when the heap covers it; for a half heap
        the run from the wall to the toe), or mm per pixel.
    threshold : grey threshold in the image's own units (0-255 for 8-bit, 0-65535 for
        16-bit); default Otsu's.
    heap : "auto" (detect from the border which tone is background), "dark" or "light".
    tilt_deg : the base line's known tilt (degrees, positive rising to the right);
        default: measured from the heap's bottom edge.
    base_row : the base line's image row (horizontal base), instead of measuring it.
    correct_tilt : set False to keep the image horizontal as the base direction.
    roi : ``(x0, y0, x1, y1)``, pixels of the photo (x1, y1 exclusive): measure only there.
    flank : "both", "left", "right" (the flank that is present: "left" = the heap rises
        from the left to its crest at a wall on the right) or "auto" (detect a half heap).
    segmentation : "auto" (try the methods, keep a plausible mask), "gray" or
        "background"; see :mod:`demcal.aor.segment`. A given ``threshold`` or ``heap``
        tone means "gray".
    background_xy : (x, y) pixel of the photo showing background, for "background".
    diagnostics : filled with what was found so far (for plotting a failure).
    """
    img = read_image(path)
    gray = to_gray_u8(img) if img.dtype == np.uint8 else to_gray(img)
    if threshold is not None:
        if not math.isfinite(threshold):
            raise InputError(f"threshold must be finite, got {threshold}")
        threshold = float(threshold) / _full_scale(img)
    colour = img.ndim == 3 and img.shape[2] >= 3
    if colour and img.dtype == np.uint8:
        preview = img[..., :3]
    else:
        preview = gray
    return image_profile(gray, base_diameter_mm=base_diameter_mm, mm_per_px=mm_per_px,
                         threshold=threshold, heap=heap, tilt_deg=tilt_deg, base_row=base_row,
                         correct_tilt=correct_tilt, source=str(path), preview=preview,
                         rgb=img[..., :3] if colour else None, roi=roi, flank=flank,
                         segmentation=segmentation, background_xy=background_xy,
                         diagnostics=diagnostics)
