"""The heap profile: a heap's upper contour seen from the side, in mm, base at y = 0.

The one type every estimator (:mod:`demcal.aor.fit`, :mod:`demcal.aor.half`) takes and
every source (a photo, :mod:`demcal.aor.image`; simulated spheres, :mod:`demcal.aor.render`)
produces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demcal.errors import InputError

__all__ = ["Profile", "MIN_POINTS", "check_profile"]

#: Fewest profile points a fit accepts (4 parameters need a margin of data).
MIN_POINTS = 12


@dataclass(frozen=True, eq=False)
class Profile:
    """A heap's upper contour seen from the side, base at ``y = 0``.

    Attributes
    ----------
    x_mm : (n,) float array, strictly increasing, horizontal position in mm.
    y_mm : (n,) float array, height above the base in mm.
    """

    x_mm: np.ndarray
    y_mm: np.ndarray

    def __post_init__(self) -> None:
        x = np.asarray(self.x_mm, dtype=float).reshape(-1)
        y = np.asarray(self.y_mm, dtype=float).reshape(-1)
        if x.shape != y.shape:
            raise InputError(f"profile x and y differ in length ({x.size} and {y.size})")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise InputError("profile holds NaN or infinite values")
        if x.size > 1 and np.any(np.diff(x) <= 0):
            raise InputError("profile x must be strictly increasing")
        object.__setattr__(self, "x_mm", x)
        object.__setattr__(self, "y_mm", y)

    def __len__(self) -> int:
        return int(self.x_mm.size)

    @property
    def height_mm(self) -> float:
        """Crest height above the base (mm)."""
        return float(self.y_mm.max()) if self.x_mm.size else 0.0

    @property
    def base_width_mm(self) -> float:
        """Width of the profile's footprint (mm)."""
        return float(self.x_mm[-1] - self.x_mm[0]) if self.x_mm.size else 0.0


def check_profile(profile) -> Profile:
    """``profile`` itself if it is a :class:`Profile`, else :class:`InputError`."""
    if not isinstance(profile, Profile):
        raise InputError(f"expected a Profile, got {type(profile).__name__}")
    return profile
