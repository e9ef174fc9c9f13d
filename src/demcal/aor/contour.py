"""Mask → heap silhouette → base line: the largest connected component (holes filled) and a
robust straight line through its bottom edge, and the upper contour in the base's frame.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from demcal.errors import InputError

__all__ = ["largest_component", "robust_line", "base_frame_contour"]


def largest_component(mask: np.ndarray) -> tuple[np.ndarray, tuple[slice, slice]]:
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


def robust_line(c: np.ndarray, r: np.ndarray) -> tuple[float, float]:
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


def base_frame_contour(col: np.ndarray, top_row: np.ndarray, a: float, b: float
                       ) -> tuple[np.ndarray, np.ndarray, tuple[float, float], float]:
    """Top-edge points (col, row) in the frame of the base line ``row = a + b col``.

    Returns ``(u, v, e, theta)``: ``u`` along the base and ``v`` above it, resampled on a
    1-px grid in ``u`` keeping the highest point per bin (the upper contour), ``v`` clipped
    at 0; ``e`` the base direction in (col, row) and ``theta`` its angle (radians).
    """
    theta = math.atan(b)                     # base direction in (col, row) coordinates
    e = (math.cos(theta), math.sin(theta))
    nrm = (math.sin(theta), -math.cos(theta))
    dc, dr = col, top_row - a
    u = dc * e[0] + dr * e[1]
    v = dc * nrm[0] + dr * nrm[1]
    ib = np.round(u - u.min()).astype(np.int64)
    vb = np.full(ib.max() + 1, -np.inf)
    np.maximum.at(vb, ib, v)
    ok = np.isfinite(vb)
    ub = np.flatnonzero(ok).astype(float) + u.min()
    return ub, np.clip(vb[ok], 0.0, None), e, theta
