"""demcal.scenes: DEM scenes of the calibration's instruments.

- :mod:`~demcal.scenes.repose`  the angle-of-repose test (funnel → heap on a disc → AoR);
  :func:`~demcal.scenes.repose.run_repose` is its entry point.
- :mod:`~demcal.scenes.packing` radii distributions and the funnel fill.
"""

from demcal.scenes.repose import ReposeResult, run_repose

__all__ = ["ReposeResult", "run_repose"]
