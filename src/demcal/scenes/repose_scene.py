"""The angle-of-repose test as a campaign scene (``scene = "repose"``, the default).

Settings: the campaign's ``[base]`` table (:class:`~demcal.config.campaign.BaseRepose`).
Responses (degrees): ``angle_deg`` (the study's Gaussian-inflection AoR of the simulated
heap's side view), ``height_diameter_deg`` (arctan 2H/D) and ``line_fit_deg`` (straight
lines through 20–80 % of the height); docs/repose.md. Factor keys: the physical parameters
of the repose config (:func:`~demcal.config.campaign.repose_parameter_keys`).

This module imports nothing heavy: :meth:`ReposeScene.run` loads the engine in the worker,
after the worker set its numba thread count.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

from demcal.config.campaign import BaseRepose, check_repose_base, repose_for, repose_parameter_keys
from demcal.scenes.base import HEAP_RESPONSES, heap_responses


class ReposeScene:
    """demcal's own AoR test: funnel → heap on a disc → AoR (:func:`~demcal.scenes.repose.run_repose`)."""

    name = "repose"
    table = "base"
    config_model = BaseRepose
    responses = HEAP_RESPONSES
    default_response = "angle_deg"

    def parameter_keys(self, settings: BaseRepose) -> frozenset[str]:
        return repose_parameter_keys()

    def check(self, settings: BaseRepose, here: Path, factors: Sequence) -> None:
        check_repose_base(settings, here, factors)

    def run_config(self, settings: BaseRepose, here: Path, values: dict[str, float], seed: int,
                   sets: Sequence[str] = ()) -> dict:
        return repose_for(settings, here, values, seed, sets).model_dump(mode="json")

    def run(self, config: dict, out_dir) -> dict:
        """Run one AoR test (in a worker, one numba thread) and return its summary."""
        import numba

        numba.set_num_threads(1)
        from demcal.config.repose import ReposeConfig
        from demcal.scenes.repose import result_summary, run_repose

        cfg = ReposeConfig.model_validate(config)
        t0 = time.perf_counter()
        summary = result_summary(run_repose(cfg, out_dir, progress=False))
        summary["wall_time_s"] = time.perf_counter() - t0
        summary["responses"], summary["refused"] = heap_responses(summary)
        return summary


SCENE = ReposeScene()
