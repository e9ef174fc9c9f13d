"""Heap / background segmentation of a side-view photo, and how plausible a mask is.

Two methods, each giving a boolean mask (True = heap) of the region of interest:

- ``gray``: Otsu's threshold on the grey level (Rec. 601 luma); the heap is the tone
  that does not fill the ROI's border (or the tone given with ``heap``).
- ``background``: a background model in CIE L*a*b*. The background colour is fitted
  to the ROI's border pixels as a plane ``Lab(x, y) = c0 + c1 x + c2 y`` per channel
  (robustly: border pixels far from the fit are dropped and it is refitted), or taken
  from a patch around a given point. Each pixel's colour difference from the model,
  ``ΔE*ab = ||Lab - Lab_bg||`` (CIE 1976), is thresholded by Otsu's method. It finds
  heaps that differ from the background in colour but hardly in grey (a light-yellow
  heap on white) or from a background with a brightness gradient.

Which side of the threshold is the heap is decided by what a heap is, not by its
brightness: each method's mask and its complement (dark or light for ``gray``; differs
from or matches the background model for ``background``) are judged by
:func:`plausibility` and scored by three cues (:func:`plausibility`'s ``cues``): it
rests on the base (its bottom edge is a near-horizontal straight line), it is widest at
the bottom, and the background reaches the top edge of the region.

``method="auto"`` judges both methods, each in both polarities, on a subsampled copy,
and keeps the first method (in :data:`METHODS` order) whose better polarity is a
plausible heap (:func:`plausibility`): one component, widest near its bottom (it stands
on its base), neither filling the ROI, nor reaching its top, nor a thin outline. All
candidates' scores are reported (``Segmentation.scores``).

The ΔE map of a large photo is computed on a grid of ``step`` px and refined to full
resolution only in a band around the coarse mask's boundary (a 12-MP photo needs
about 1 % of its pixels in L*a*b* instead of all of them).
All filters are scikit-image's (``color.rgb2lab``, ``filters.threshold_otsu``,
``morphology``); no hand-made ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from skimage import color, filters, morphology

from demcal.aor.contour import robust_line
from demcal.aor.heapmask import (MIN_AREA_FRACTION, MIN_SOLIDITY, MIN_WIDTH_FRACTION,
                                 otsu_threshold)
from demcal.errors import InputError

__all__ = ["Segmentation", "Plausibility", "METHODS", "segment", "gray_mask",
           "background_mask", "plausibility", "BASE_MAX_SLOPE_DEG"]

#: The segmentation methods, in the order ``auto`` tries them.
METHODS = ("gray", "background")
#: Subsampled copies for ``auto``'s trials and the coarse ΔE map hold about this many pixels.
_TRIAL_PIXELS = 400_000
#: Methods scored only for the record (a method before them was plausible) are judged on
#: copies of about this many pixels.
_SCORE_PIXELS = 100_000
#: Border strip used for the background model (fraction of the ROI's smaller side, ≥ 2 px).
_BORDER_FRACTION = 0.02
#: The "rests on the base" cue: the mask's bottom edge must follow a line this close to
#: horizontal (degrees); a steeper bottom edge is a flank seen from above, not a base.
BASE_MAX_SLOPE_DEG = 15.0


@dataclass(frozen=True)
class Plausibility:
    """How heap-like a mask is: ``ok`` and, if not, the first ``reason`` that failed.

    A plausible mask may still carry a caveat in ``reason`` (another region of about
    the heap's size: two heaps in one figure). The cues, each in [0, 1], and their sum
    ``score`` say how heap-like the largest component is: ``rests_on_base`` (fraction of
    its central columns whose bottom lies on a near-horizontal line), ``widest_at_bottom``
    (mean width of its lowest third / that plus the mean width of its top third) and
    ``background_at_top`` (fraction of the region's top row it leaves to background).
    """

    ok: bool
    reason: str
    area_fraction: float = 0.0
    solidity: float = 0.0
    dominance: float = 0.0
    rests_on_base: float = 0.0
    widest_at_bottom: float = 0.0
    background_at_top: float = 0.0

    @property
    def score(self) -> float:
        """The sum of the three heap cues (0-3)."""
        return self.rests_on_base + self.widest_at_bottom + self.background_at_top

    def cues(self) -> dict:
        """The cues and score, rounded for a JSON record."""
        return {"rests_on_base": round(self.rests_on_base, 3),
                "widest_at_bottom": round(self.widest_at_bottom, 3),
                "background_at_top": round(self.background_at_top, 3),
                "score": round(self.score, 3)}


@dataclass(frozen=True)
class Segmentation:
    """A heap mask and how it was found.

    ``threshold`` is in the method's units: a grey fraction of full scale for
    ``gray``, ΔE*ab for ``background``. ``tried`` lists, for ``auto``, each method's
    plausibility verdict, in order, up to the one used: ``{"method", "plausible",
    "reason", "heap", "score"}`` (``heap``: the polarity kept). ``scores`` lists every
    candidate judged (each method in each polarity) with its cues; ``polarity`` is the
    one used (``dark``/``light`` for ``gray``, ``differs``/``matches`` for ``background``).
    """

    mask: np.ndarray
    method: str
    threshold: float
    heap_is_dark: bool
    plausible: bool = True
    reason: str = ""
    tried: tuple = field(default_factory=tuple)
    scores: tuple = field(default_factory=tuple)
    polarity: str = ""


def _step(shape: tuple[int, int], target: int = _TRIAL_PIXELS) -> int:
    return max(1, int(math.sqrt(shape[0] * shape[1] / target)))


def gray_mask(gray: np.ndarray, threshold: float | None = None, heap: str = "auto"
              ) -> tuple[np.ndarray, float, bool]:
    """Otsu (or given) threshold of a grey image: (mask, threshold as a fraction, heap is dark).

    ``gray`` is uint8 or float in [0, 1]; ``threshold`` a fraction of full scale.
    """
    h, w = gray.shape
    full = 255.0 if gray.dtype == np.uint8 else 1.0
    s = _step(gray.shape, 1_000_000)
    sample = gray[::s, ::s].astype(np.float32) / np.float32(full)
    lo, hi = np.percentile(sample, [0.5, 99.5])
    if hi - lo < 0.04:
        raise InputError("no heap found: the image is uniform (blank or all one tone)")
    t = otsu_threshold(sample) if threshold is None else float(threshold)
    if not (0.0 < t < 1.0):
        raise InputError("threshold outside the image's grey range")
    if heap == "auto":
        # Which side is the heap: the polarity whose mask is the more heap-like.
        st = _step(gray.shape)
        g = gray[::st, ::st]
        dark, light = plausibility(g < t * full), plausibility(g > t * full)
        heap_is_dark = _key(dark) >= _key(light)
    else:
        heap_is_dark = heap == "dark"
    mask = gray < t * full if heap_is_dark else gray > t * full
    return mask, t, heap_is_dark


def _key(p: Plausibility) -> tuple[bool, float]:
    """Order of candidates: plausible first, then by heap cues."""
    return (p.ok, p.score)


def _rgb_float(rgb: np.ndarray) -> np.ndarray:
    if rgb.dtype == np.uint8:
        return rgb[..., :3].astype(np.float32) / np.float32(255.0)
    if rgb.dtype == np.uint16:
        return rgb[..., :3].astype(np.float32) / np.float32(65535.0)
    return np.clip(rgb[..., :3].astype(np.float32), 0.0, 1.0)


def _lab(rgb: np.ndarray) -> np.ndarray:
    """CIE L*a*b* (D65) of an (..., 3) RGB array (sRGB), float32."""
    return color.rgb2lab(_rgb_float(rgb)).astype(np.float32)


def _design(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Plane terms (1, x, y) with x, y scaled to [0, 1] over the ROI."""
    h, w = shape
    return np.stack([np.ones(rows.shape, np.float32), cols / max(1, w - 1),
                     rows / max(1, h - 1)], axis=-1).astype(np.float32)


@dataclass(frozen=True)
class _BackgroundModel:
    coef: np.ndarray          # (3 terms, 3 channels)
    shape: tuple[int, int]    # of the full-resolution ROI

    def at(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return _design(rows, cols, self.shape) @ self.coef


def _fit_background(rgb: np.ndarray, step: int, sample_rc: tuple[float, float] | None
                    ) -> _BackgroundModel:
    """Background colour model from the ROI border (robust plane) or a patch at (row, col)."""
    h, w = rgb.shape[:2]
    if sample_rc is not None:
        r, c = (int(round(v)) for v in sample_rc)
        if not (0 <= r < h and 0 <= c < w):
            raise InputError("--background point lies outside the region of interest")
        k = max(2, min(h, w) // 100)
        patch = rgb[max(0, r - k):r + k + 1, max(0, c - k):c + k + 1]
        lab = _lab(patch).reshape(-1, 3)
        coef = np.zeros((3, 3), np.float32)
        coef[0] = np.median(lab, axis=0)
        return _BackgroundModel(coef, (h, w))
    b = max(2, int(_BORDER_FRACTION * min(h, w)))
    # Top strip and the upper two thirds of both sides: the base and the stand are below.
    rr, cc = np.mgrid[0:h:step, 0:w:step]
    sel = (rr < b) | (((cc < b) | (cc >= w - b)) & (rr < 2 * h // 3))
    rows, cols = rr[sel].astype(np.float32), cc[sel].astype(np.float32)
    lab = _lab(rgb[rr[sel], cc[sel]][:, None, :])[:, 0, :]
    X = _design(rows, cols, (h, w))
    keep = np.ones(lab.shape[0], bool)
    coef = np.zeros((3, 3), np.float32)
    for _ in range(4):
        coef, *_ = np.linalg.lstsq(X[keep], lab[keep], rcond=None)
        d = np.linalg.norm(lab - X @ coef, axis=1)
        mad = float(np.median(np.abs(d[keep] - np.median(d[keep]))))
        new = d <= np.median(d[keep]) + max(2.0, 4.0 * 1.4826 * mad)
        if new.sum() < 0.3 * new.size or np.array_equal(new, keep):
            break
        keep = new
    return _BackgroundModel(coef.astype(np.float32), (h, w))


def _delta_e(rgb_px: np.ndarray, rows: np.ndarray, cols: np.ndarray,
             model: _BackgroundModel) -> np.ndarray:
    """ΔE*ab of pixels (N, 3) at (rows, cols) from the background model."""
    lab = _lab(rgb_px[:, None, :])[:, 0, :]
    return np.linalg.norm(lab - model.at(rows.astype(np.float32), cols.astype(np.float32)),
                          axis=1)


def _otsu(values: np.ndarray) -> float:
    hist, edges = np.histogram(values, bins=256)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return float(filters.threshold_otsu(hist=(hist, centres)))


def background_mask(rgb: np.ndarray, *, sample_rc: tuple[float, float] | None = None,
                    threshold: float | None = None, full_resolution: bool = True
                    ) -> tuple[np.ndarray, float]:
    """Mask of the pixels whose colour differs from the background model: (mask, ΔE threshold).

    ``rgb`` is the ROI (rows × cols × 3, uint8/uint16/float). With ``full_resolution``
    False the mask is on the ``step``-px grid only (for trials).
    """
    if rgb.ndim != 3 or rgb.shape[2] < 3:
        raise InputError("the background method needs a colour image (got a grey one)")
    h, w = rgb.shape[:2]
    s = _step((h, w))
    model = _fit_background(rgb, s, sample_rc)
    sub = rgb[::s, ::s]
    rr, cc = np.mgrid[0:h:s, 0:w:s]
    de = np.linalg.norm(_lab(sub) - model.at(rr.astype(np.float32), cc.astype(np.float32)),
                        axis=-1)
    if float(np.percentile(de, 99.5) - np.percentile(de, 0.5)) < 2.0:
        raise InputError("no heap found: no colour stands out from the background")
    t = _otsu(de.ravel()) if threshold is None else float(threshold)
    coarse = de > t
    if not full_resolution or s == 1:
        return coarse, t
    # Refine near the coarse boundary only: elsewhere every pixel of a coarse cell agrees.
    fp = np.ones((3, 3), bool)
    band = morphology.dilation(coarse, fp) & ~morphology.erosion(coarse, fp)
    mask = np.repeat(np.repeat(coarse, s, axis=0), s, axis=1)[:h, :w]
    band_full = np.repeat(np.repeat(band, s, axis=0), s, axis=1)[:h, :w]
    r, c = np.nonzero(band_full)
    mask[r, c] = _delta_e(rgb[r, c, :3], r, c, model) > t
    return mask, t


def plausibility(mask: np.ndarray) -> Plausibility:
    """Is ``mask`` (True = heap) a plausible heap in its ROI?

    Criteria, checked in this order: something stands out (largest 4-connected
    component ≥ 0.2 % of the ROI, ≥ 5 % of its width); it does not fill the ROI
    (bounding box = ROI, or > 90 % of its area); it does not reach the ROI's top
    (a heap stands below it; the background, a stand or a funnel does not); it is
    solid, not an outline
    (area / Σ column spans ≥ 0.85); it dominates (≥ 2× the next component); and it
    stands on its base (its widest row is not in its upper 40 %: a post
    may hang below the disc, but a funnel is widest at its top). A component that does
    not dominate but stands on its base is plausible with the caveat in ``reason``.
    The heap cues are computed for every mask with a component (see :class:`Plausibility`).
    """
    h, w = mask.shape
    labels, n = ndimage.label(mask)
    if n == 0:
        return Plausibility(False, "nothing stands out from the background")
    sizes = np.bincount(labels.ravel())[1:]
    order = np.argsort(sizes)[::-1]
    k = int(order[0]) + 1
    area = int(sizes[k - 1])
    second = int(sizes[order[1]]) if n > 1 else 0
    rs, cs = ndimage.find_objects(labels)[k - 1]
    comp = labels[rs, cs] == k
    cols_any = comp.any(axis=0)
    top = np.argmax(comp, axis=0)
    bottom = comp.shape[0] - 1 - np.argmax(comp[::-1], axis=0)
    span = int(np.where(cols_any, bottom - top + 1, 0).sum())
    solidity = area / max(1, span)
    frac = area / float(h * w)
    dominance = area / max(1, second)
    stats = dict(area_fraction=frac, solidity=solidity, dominance=dominance,
                 **_cues(comp, cols_any, bottom, rs, w))
    width = int(cols_any.sum())
    if frac < MIN_AREA_FRACTION or width < MIN_WIDTH_FRACTION * w:
        return Plausibility(False, "nothing heap-sized stands out", **stats)
    if (rs.start == 0 and rs.stop == h and cs.start == 0 and cs.stop == w) or frac > 0.9:
        return Plausibility(False, "the mask fills the region", **stats)
    if rs.start == 0:
        return Plausibility(False, "the mask reaches the top of the region", **stats)
    if solidity < MIN_SOLIDITY:
        return Plausibility(False, f"a thin outline, not a solid heap (solidity {solidity:.2f})",
                            **stats)
    widths = comp.sum(axis=1)
    # the lowest of the rows within 2 % of the widest (a box is widest at its bottom too)
    widest = int(np.flatnonzero(widths >= 0.98 * widths.max())[-1])
    standing = widest >= 0.4 * (comp.shape[0] - 1)
    if dominance < 2.0:
        # Another region of about its size: two heaps in one figure are still heaps (the
        # largest is measured, with this caveat), a mask broken into pieces is not.
        return Plausibility(standing, "no dominant component" + (
            " (another region of about the heap's size is in view: set --roi)"
            if standing else ""), **stats)
    if not standing:
        return Plausibility(False, "widest above its bottom: not standing on a base", **stats)
    return Plausibility(True, "", **stats)


def _cues(comp: np.ndarray, cols_any: np.ndarray, bottom: np.ndarray, rs: slice,
          roi_width: int) -> dict:
    """The three heap cues of a component (cropped to its box) in a region ``roi_width`` wide."""
    widths = comp.sum(axis=1).astype(float)
    third = max(1, widths.size // 3)
    wt, wb = float(widths[:third].mean()), float(widths[-third:].mean())
    widest_at_bottom = wb / (wb + wt) if wb + wt > 0 else 0.0
    background_at_top = 1.0 if rs.start > 0 else 1.0 - float(comp[0].sum()) / roi_width
    c = np.flatnonzero(cols_any).astype(float)
    b = bottom[cols_any].astype(float)
    rests = 0.0
    if c.size >= 10:
        inner = slice(int(0.1 * c.size), max(int(0.9 * c.size), int(0.1 * c.size) + 2))
        a0, slope = robust_line(c[inner], b[inner])
        if abs(math.degrees(math.atan(slope))) <= BASE_MAX_SLOPE_DEG:
            tol = max(1.5, 0.03 * comp.shape[0])
            rests = float(np.mean(np.abs(b[inner] - (a0 + slope * c[inner])) <= tol))
    return dict(rests_on_base=rests, widest_at_bottom=widest_at_bottom,
                background_at_top=background_at_top)


#: How a method's two polarities are named, heap side first.
POLARITIES = {"gray": ("dark", "light"), "background": ("differs", "matches")}


def _trial_candidates(m: str, gray: np.ndarray, rgb: np.ndarray | None, s: int,
                      threshold: float | None, heap: str, background_rc
                      ) -> dict[str, Plausibility]:
    """Each polarity of method ``m`` judged on the ``s``-subsampled copy: {polarity: verdict}."""
    if m == "gray":
        g = gray[::s, ::s]
        _, t, _ = gray_mask(g, threshold, "dark")
        full = 255.0 if g.dtype == np.uint8 else 1.0
        pols = {"dark": g < t * full, "light": g > t * full}
        if heap != "auto":
            pols = {heap: pols[heap]}
    else:
        rc = None if background_rc is None else (background_rc[0] / s, background_rc[1] / s)
        trial, _ = background_mask(rgb[::s, ::s], sample_rc=rc, full_resolution=False)
        pols = {"differs": trial, "matches": ~trial}
    return {k: plausibility(v) for k, v in pols.items()}


def _full_mask(m: str, polarity: str, gray, rgb, threshold, background_rc
               ) -> tuple[np.ndarray, float, bool]:
    """The full-resolution mask of method ``m`` in ``polarity``: (mask, threshold, dark)."""
    if m == "gray":
        return gray_mask(gray, threshold, polarity)
    mask, t = background_mask(rgb, sample_rc=background_rc)
    if polarity == "matches":
        mask = ~mask
    return mask, t, _is_dark(gray, mask)


def _score_record(m: str, pol: str, p: Plausibility) -> dict:
    return {"method": m, "heap": pol, "plausible": p.ok, "reason": p.reason, **p.cues()}


def segment(gray: np.ndarray, rgb: np.ndarray | None, *, method: str = "auto",
            threshold: float | None = None, heap: str = "auto",
            background_rc: tuple[float, float] | None = None) -> Segmentation:
    """Segment the ROI (``gray`` and, if colour, ``rgb`` of the same size) by ``method``.

    ``method``: ``auto`` (judge :data:`METHODS`, each in both polarities, keep the first
    method whose better polarity is plausible; when none is, the one that failed latest
    in :func:`plausibility`'s order of checks, then the best-scored, reported as
    implausible), ``gray`` or ``background``. A given ``threshold`` (grey fraction) or
    ``heap`` tone implies ``gray``; a ``background_rc`` sample implies ``background``.
    Within a method the polarity (which side is the heap) is the plausible one with the
    higher heap-cue score, unless ``heap`` gives it.
    """
    if method not in ("auto", *METHODS):
        raise InputError(f"segmentation must be auto, {', '.join(METHODS)}; got {method!r}")
    colour = rgb is not None and rgb.ndim == 3 and rgb.shape[2] >= 3
    if method == "auto":
        if threshold is not None or heap != "auto":
            method = "gray"
        elif background_rc is not None:
            method = "background"
    if method == "background" and not colour:
        raise InputError("the background segmentation needs a colour image")
    s = _step(gray.shape)
    order = [method] if method != "auto" else [m for m in METHODS
                                                if m != "background" or colour]
    tried, verdicts, scores = [], {}, []
    for m in order:
        # once a method is plausible the later ones are only scored (for the record), on
        # a coarser copy of about _SCORE_PIXELS
        st = s if not any(t["plausible"] for t in tried) else max(s, _step(gray.shape,
                                                                           _SCORE_PIXELS))
        try:
            cands = _trial_candidates(m, gray, rgb, st, threshold, heap, background_rc)
        except InputError as exc:
            if method != "auto":
                raise
            p = Plausibility(False, str(exc))
            verdicts[m] = ("", p)
            tried.append({"method": m, "plausible": False, "reason": p.reason, "heap": None,
                          "score": None})
            continue
        pol = max(cands, key=lambda k: _key(cands[k]))        # first polarity among equals
        verdicts[m] = (pol, cands[pol])
        scores.extend(_score_record(m, k, v) for k, v in cands.items())
        tried.append({"method": m, "plausible": cands[pol].ok, "reason": cands[pol].reason,
                      "heap": pol, "score": round(cands[pol].score, 3)})
    rank = ["nothing", "the mask fills", "the mask reaches", "a thin outline", "no dominant",
            "widest above"]

    def order_key(m):
        p = verdicts[m][1]
        if p.ok:
            return (len(rank), 0.0)
        return (next((i for i, r in enumerate(rank) if p.reason.startswith(r)), -1), p.score)

    best = next((m for m in verdicts if verdicts[m][1].ok), None)
    if best is None:
        best = max(verdicts, key=order_key)                   # first in METHODS order among equals
    first_ok = next((i for i, t in enumerate(tried) if t["plausible"]), len(tried) - 1)
    tried = tried[:first_ok + 1]                              # the trials up to the one kept
    pol, p = verdicts[best]
    if not pol:                                               # every method raised
        raise InputError(p.reason)
    mask, t, dark = _full_mask(best, pol, gray, rgb, threshold, background_rc)
    return Segmentation(mask, best, t, dark, p.ok, p.reason,
                        tuple(tried) if method == "auto" else (), tuple(scores), pol)


def _is_dark(gray: np.ndarray, mask: np.ndarray) -> bool:
    s = _step(gray.shape)
    g, m = gray[::s, ::s], mask[::s, ::s]
    if not m.any() or m.all():
        return True
    return bool(np.mean(g[m]) < np.mean(g[~m]))
