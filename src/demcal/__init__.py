"""demcal: calibrate DEM parameters of cohesive bulk materials from angle-of-repose tests.

Areas (see docs/design.md):

- :mod:`demcal.aor`      angle of repose from photos and from simulated heaps
- :mod:`demcal.dem`      the DEM engine (Hertz-Mindlin + JKR cohesion + rolling friction)
- :mod:`demcal.scenes`   the angle-of-repose test as a DEM scene
- :mod:`demcal.doe`      designed experiments, response surfaces, optimizer
- :mod:`demcal.moisture` angle of repose against moisture content
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("demcal")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.1.0+src"

from demcal.errors import DemcalError, InputError

__all__ = ["__version__", "DemcalError", "InputError"]
