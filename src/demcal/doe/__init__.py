"""demcal.doe — designed experiments, response surfaces and the desirability optimizer.

Plain functions on :class:`pandas.DataFrame` tables and dataclasses; see ``docs/doe.md``.
"""

from demcal.doe.analysis import (ResponseSurfaceResult, ScreeningResult, analyze_screening,
                                 fit_response_surface, lenth_pse)
from demcal.doe.designs import (bbd_matrix, box_behnken, pb_matrix, plackett_burman,
                                steepest_ascent)
from demcal.doe.factors import Factor, actual_frame, coded_frame, load_factors
from demcal.doe.model import ResponseModel
from demcal.doe.optimize import Goal, OptimizationResult, Solution, SolutionFamily, desirability, optimize
from demcal.doe.tables import read_csv, write_csv

__all__ = [
    "Factor", "load_factors", "coded_frame", "actual_frame",
    "plackett_burman", "box_behnken", "steepest_ascent", "pb_matrix", "bbd_matrix",
    "analyze_screening", "fit_response_surface", "lenth_pse", "ScreeningResult", "ResponseSurfaceResult",
    "ResponseModel", "optimize", "Goal", "desirability", "Solution", "SolutionFamily", "OptimizationResult",
    "read_csv", "write_csv",
]
