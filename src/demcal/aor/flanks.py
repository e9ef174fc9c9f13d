"""Which flank(s) a photo's profile shows: a full heap, or a half heap cut by a wall.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FLANKS", "HALF_CREST_FRACTION", "HALF_WALL_HEIGHT", "detect_flank"]

FLANKS = ("both", "left", "right", "auto")
#: ``flank="auto"``: a half heap when the crest is this close to one end of the profile
#: (fraction of its width) ...
HALF_CREST_FRACTION = 0.05
#: ... and the profile at that end still stands this high (fraction of the crest): a wall.
HALF_WALL_HEIGHT = 0.5


def detect_flank(vb: np.ndarray, ub_col_end: tuple[bool, bool]) -> tuple[str, str]:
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
