"""Annotation marks drawn over a photo (thin lines, dots, label boxes): found and painted out
before segmentation.

An author's figure often carries marks over the heap: thin black lines (tangents, a base
line), coloured dots (inflection points) and label boxes of one colour with the angle
written in them. None of them is heap or background, and each joins whichever mask it
touches. Found on the region of interest:

- **thin dark strokes**: near-black pixels (grey < :data:`STROKE_MAX_GRAY`) that a grey
  closing of :data:`STROKE_WIDTH_PX` px removes (black top-hat > :data:`STROKE_CONTRAST`),
  in pieces at least :data:`STROKE_MIN_LENGTH_PX` long (along their skeleton) and on
  average less than half that width wide: lines. A heap's own body is wider and stays (but the last few pixels of a
  near-black heap's toe can be taken for a stroke).
- **saturated dots and strokes**: pixels of high chroma (max − min of R, G, B ≥
  :data:`DOT_MIN_CHROMA`) in regions smaller than :data:`DOT_MAX_FRACTION` of the region.
- **label boxes**: near-white regions (grey ≥ :data:`BOX_MIN_GRAY`) that fill their
  bounding box once their holes are filled, hold text (at least two holes), and are
  uniform (a grain texture is not).

Strokes and dots are painted with the nearest unmarked pixel (they are thin, so the
boundary they cross is restored to within their half-width). A label box can hide the
heap's surface, so the photo pipeline also drops the contour's columns whose top edge
lies in a box (:attr:`Marks.boxes`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

__all__ = ["Marks", "find_marks", "paint_out", "STROKE_WIDTH_PX", "STROKE_MIN_LENGTH_PX",
           "STROKE_MAX_GRAY",
           "STROKE_CONTRAST", "DOT_MIN_CHROMA", "DOT_MAX_FRACTION", "BOX_MIN_GRAY"]

#: Strokes narrower than this (px) and at least STROKE_MIN_LENGTH_PX long are marks ...
STROKE_WIDTH_PX = 7
STROKE_MIN_LENGTH_PX = 20
#: ... when nearly black (grey fraction below this) ...
STROKE_MAX_GRAY = 0.15
#: ... and darker than their surroundings by this much (black top-hat, grey fraction).
STROKE_CONTRAST = 0.25
#: Saturated marks: chroma (max - min of R, G, B, fraction) at least this ...
DOT_MIN_CHROMA = 0.45
#: ... in regions smaller than this fraction of the region of interest.
DOT_MAX_FRACTION = 0.005
#: Label boxes: near-white (grey fraction at least this), uniform, holding text.
BOX_MIN_GRAY = 0.92
#: Largest box (fraction of the region) and the most grey sd (fraction) inside it.
_BOX_MAX_FRACTION = 0.05
_BOX_MAX_SD = 0.035
#: Marks are found at full resolution up to this many pixels, on a 2-px grid above it.
_FULL_RES_PIXELS = 4_000_000


@dataclass(frozen=True)
class Marks:
    """Marks found in a region: ``mask`` (True = painted out, region-sized), how many of each
    kind, and the label boxes as ``(row0, col0, row1, col1)`` (region pixels, exclusive)."""

    mask: np.ndarray
    n_strokes: int = 0
    n_dots: int = 0
    boxes: tuple[tuple[int, int, int, int], ...] = field(default_factory=tuple)

    @property
    def any(self) -> bool:
        """Whether anything was found."""
        return bool(self.n_strokes or self.n_dots or self.boxes)

    def record(self) -> dict:
        """JSON-ready counts: ``{"lines", "dots", "boxes", "pixels"}``."""
        return {"lines": self.n_strokes, "dots": self.n_dots, "boxes": len(self.boxes),
                "pixels": int(self.mask.sum())}


def _gray8(gray: np.ndarray) -> np.ndarray:
    if gray.dtype == np.uint8:
        return gray
    return (np.clip(gray, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def _boxes(g8: np.ndarray) -> list[tuple[int, int, int, int]]:
    h, w = g8.shape
    bright = g8 >= int(BOX_MIN_GRAY * 255)
    labels, n = ndimage.label(bright)
    out = []
    if n == 0:
        return out
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        rs, cs = sl
        bh, bw = rs.stop - rs.start, cs.stop - cs.start
        if bh < 12 or bw < 20 or rs.start == 0 or cs.start == 0 or rs.stop == h or cs.stop == w:
            continue
        if bh * bw > _BOX_MAX_FRACTION * h * w or bh * bw < 0.0002 * h * w:
            continue
        comp = labels[sl] == k
        filled = ndimage.binary_fill_holes(comp)
        if filled.sum() < 0.85 * bh * bw:
            continue                                   # not a box
        holes, nh = ndimage.label(filled & ~comp)
        if nh < 2 or (filled & ~comp).sum() < 0.03 * bh * bw:
            continue                                   # no text in it
        core = ndimage.binary_erosion(comp, iterations=2)
        if core.sum() < 20 or float(g8[sl][core].std()) > _BOX_MAX_SD * 255:
            continue                                   # textured: grains, not a box
        out.append((rs.start, cs.start, rs.stop, cs.stop))
    return out


def _straight_pieces(pts: np.ndarray) -> list[np.ndarray]:
    """The straight pieces of a stroke's pixels (row, col): the stroke itself when it is
    straight (rms distance from its axis at most 1.5 px), else the lines a Hough transform
    finds in it (crossing tangents), each as the pixels within 1.5 px of it."""
    mid = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - mid, full_matrices=False)
    if float(np.sqrt(np.mean(((pts - mid) @ vt[1]) ** 2))) <= 1.5:
        return [pts]
    from skimage.transform import hough_line, hough_line_peaks

    r0, c0 = pts.min(axis=0).astype(int)
    img = np.zeros(tuple(pts.max(axis=0).astype(int) - (r0, c0) + 1), bool)
    img[pts[:, 0].astype(int) - r0, pts[:, 1].astype(int) - c0] = True
    acc, angles, dists = hough_line(img, theta=np.linspace(-np.pi / 2, np.pi / 2, 360,
                                                           endpoint=False))
    out = []
    for _, ang, dist in zip(*hough_line_peaks(acc, angles, dists, num_peaks=4,
                                              threshold=2 * STROKE_MIN_LENGTH_PX)):
        # hough_line's line: x cos(a) + y sin(a) = dist, x = column, y = row
        off = (pts[:, 1] - c0) * np.cos(ang) + (pts[:, 0] - r0) * np.sin(ang) - dist
        sel = pts[np.abs(off) <= 1.5]
        if sel.shape[0] >= 2 * STROKE_MIN_LENGTH_PX:
            out.append(sel)
    return out


def _extend_line(stroke: np.ndarray, g8: np.ndarray, lab: np.ndarray, i: int, sl) -> None:
    """Follow a stroke's straight pieces beyond their ends while the centre line stays
    near-black.

    Where a line runs close to the heap (a tangent near its point of contact) the closing
    cannot tell line from heap, so the stroke found stops short: each straight piece
    (:func:`_straight_pieces`) is continued along its axis, one pixel at a time, while the
    darkest pixel across it is near-black, and that band is marked too.
    """
    rr, cc = np.nonzero(lab[sl] == i)
    if rr.size < 2 * STROKE_MIN_LENGTH_PX:
        return
    pts = np.c_[rr + sl[0].start, cc + sl[1].start].astype(float)
    for piece in _straight_pieces(pts):
        _extend_piece(stroke, g8, piece)


def _extend_piece(stroke: np.ndarray, g8: np.ndarray, pts: np.ndarray) -> None:
    mid = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - mid, full_matrices=False)
    d, nrm = vt[0], vt[1]
    along = (pts - mid) @ d
    across = (pts - mid) @ nrm
    half = max(1.0, float(np.abs(across).max()))
    h, w = g8.shape
    dark = STROKE_MAX_GRAY * 255
    offs = np.arange(-np.ceil(half) - 1, np.ceil(half) + 2)
    for sign, start in ((1.0, along.max()), (-1.0, along.min())):
        t, miss = start, 0
        while miss < 3:
            t += sign
            q = mid + t * d
            r = np.rint(q[0] + offs * nrm[0]).astype(int)
            c = np.rint(q[1] + offs * nrm[1]).astype(int)
            ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            if not ok.any():
                break
            if g8[r[ok], c[ok]].min() < dark:
                miss = 0
                inner = ok & (np.abs(offs) <= half)
                stroke[r[inner], c[inner]] = True
            else:
                miss += 1


def find_marks(gray: np.ndarray, rgb: np.ndarray | None = None) -> Marks:
    """Find annotation marks in a region (``gray`` uint8 or float in [0, 1]; ``rgb`` the
    same region in colour, or None): see the module's description."""
    h, w = gray.shape
    step = 1 if h * w <= _FULL_RES_PIXELS else 2
    g8 = _gray8(gray)[::step, ::step]
    k = max(3, (STROKE_WIDTH_PX // step) | 1)           # odd
    stroke = np.zeros(g8.shape, bool)
    dark = g8 < STROKE_MAX_GRAY * 255
    rows = np.flatnonzero(dark.any(axis=1))
    if rows.size:                                      # the closing only where black pixels are
        cols = np.flatnonzero(dark.any(axis=0))
        r0, r1 = max(0, rows[0] - k), rows[-1] + k + 1
        c0, c1 = max(0, cols[0] - k), cols[-1] + k + 1
        sub = g8[r0:r1, c0:c1]
        closed = ndimage.grey_closing(sub, size=(k, k))
        stroke[r0:r1, c0:c1] = ((closed.astype(np.int16) - sub) > STROKE_CONTRAST * 255) & dark[
            r0:r1, c0:c1]
    lab, n_strokes = ndimage.label(stroke, structure=np.ones((3, 3), bool))
    if n_strokes:
        # A stroke is long and thin: at least STROKE_MIN_LENGTH_PX long and on average
        # narrower than STROKE_WIDTH_PX (a small dark heap of a few pixels is not a stroke).
        from skimage.morphology import skeletonize

        sizes = np.bincount(lab.ravel(), minlength=n_strokes + 1)
        # length along the stroke: its skeleton's pixels (an X of two lines is two lines long)
        length = np.bincount(lab[skeletonize(stroke)], minlength=n_strokes + 1) * step
        keep = (length >= STROKE_MIN_LENGTH_PX) & (
            sizes * step * step < 0.5 * STROKE_WIDTH_PX * np.maximum(length, 1))
        stroke = keep[lab]
        n_strokes = int(keep.sum())
        boxes_of = ndimage.find_objects(lab)
        for i in np.flatnonzero(keep):
            _extend_line(stroke, g8, lab, int(i), boxes_of[i - 1])
    dots = np.zeros_like(stroke)
    n_dots = 0
    if rgb is not None and rgb.ndim == 3 and rgb.shape[2] >= 3:
        c = rgb[::step, ::step, :3]
        full = 255.0 if c.dtype == np.uint8 else 65535.0 if c.dtype == np.uint16 else 1.0
        r, g, b = c[..., 0], c[..., 1], c[..., 2]
        hi = np.maximum(np.maximum(r, g), b).astype(np.float32)
        lo = np.minimum(np.minimum(r, g), b)
        sat = hi - lo >= np.float32(DOT_MIN_CHROMA * full)
        lab, nd = ndimage.label(sat, structure=np.ones((3, 3), bool))
        if nd:
            sizes = np.bincount(lab.ravel())
            keep = (sizes >= 4) & (sizes <= DOT_MAX_FRACTION * sat.size)
            keep[0] = False
            dots = keep[lab]
            n_dots = int(keep.sum())
    boxes = _boxes(g8)
    mask = stroke | dots
    if mask.any():
        mask = ndimage.binary_dilation(mask, iterations=2)   # their antialiased rims
    for r0, c0, r1, c1 in boxes:
        mask[max(0, r0 - 3):r1 + 3, max(0, c0 - 3):c1 + 3] = True
    if step > 1:
        mask = np.repeat(np.repeat(mask, step, axis=0), step, axis=1)[:h, :w]
        mask = ndimage.binary_dilation(mask)
        boxes = [(r0 * step, c0 * step, r1 * step, c1 * step) for r0, c0, r1, c1 in boxes]
    boxes = tuple((max(0, r0 - 3), max(0, c0 - 3), min(h, r1 + 3), min(w, c1 + 3))
                  for r0, c0, r1, c1 in boxes)
    return Marks(mask, n_strokes, n_dots, boxes)


def paint_out(marks: Marks, *images: np.ndarray | None) -> list[np.ndarray | None]:
    """Copies of ``images`` (region-sized, grey or colour) with each marked pixel replaced by
    the nearest unmarked one; None stays None."""
    if not marks.mask.any():
        return list(images)
    rows, cols = np.nonzero(marks.mask)
    r0, r1 = max(0, rows.min() - 2), rows.max() + 3
    c0, c1 = max(0, cols.min() - 2), cols.max() + 3
    sub = marks.mask[r0:r1, c0:c1]
    idx = ndimage.distance_transform_edt(sub, return_distances=False, return_indices=True)
    out = []
    for img in images:
        if img is None:
            out.append(None)
            continue
        img = img.copy()
        crop = img[r0:r1, c0:c1]
        crop[sub] = crop[idx[0][sub], idx[1][sub]]
        out.append(img)
    return out
