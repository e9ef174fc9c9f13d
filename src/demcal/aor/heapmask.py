"""What a heap mask must be: the size and solidity thresholds, and Otsu's threshold.

Shared by the segmentation (:mod:`demcal.aor.segment`, which judges masks) and the
photo pipeline (:mod:`demcal.aor.image`, which refuses a region that is no heap).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MIN_AREA_FRACTION", "MIN_WIDTH_FRACTION", "MIN_SOLIDITY", "otsu_threshold"]

#: A heap must cover at least this fraction of the image ...
MIN_AREA_FRACTION = 0.002
#: ... span at least this fraction of its width ...
MIN_WIDTH_FRACTION = 0.05
#: ... and be solid: area / sum over columns of (bottom - top + 1) at least this.
MIN_SOLIDITY = 0.85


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
