"""demcal.aor: angle of repose from photographs and from simulated heaps.

One estimator for both: a photo (:mod:`~demcal.aor.image`) or a heap of spheres
(:mod:`~demcal.aor.render`) becomes a :class:`~demcal.aor.fit.Profile` (upper
contour in mm, base at y = 0), which :func:`~demcal.aor.fit.gaussian_aor` measures.
"""

from demcal.aor.fit import (
    GaussianAoR,
    LineAoR,
    Profile,
    gaussian,
    gaussian_aor,
    height_diameter_aor,
    line_fit_aor,
    split_gaussian,
)
from demcal.aor.render import heap_particles, heap_profile, plot_profile_fit, silhouette_image

__all__ = [
    "GaussianAoR",
    "LineAoR",
    "Profile",
    "gaussian",
    "gaussian_aor",
    "heap_particles",
    "heap_profile",
    "height_diameter_aor",
    "line_fit_aor",
    "plot_profile_fit",
    "silhouette_image",
    "split_gaussian",
]
