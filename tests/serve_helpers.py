"""Campaign folders for the ``demcal serve`` tests, written with the real run store."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from demcal.calibrate.store import RunStore

REPO = Path(__file__).resolve().parents[1]
PHOTOS = REPO / "examples" / "photos"


def tiny_png(path: Path, value: int = 128) -> bytes:
    """Write a 20×20 grey PNG; returns its bytes."""
    import imageio.v3 as iio

    iio.imwrite(path, np.full((20, 20), value, dtype=np.uint8))
    return path.read_bytes()


def key(i: int) -> str:
    return f"{i:016x}" + "ab" * 24


def make_campaign(d: Path, *, n_done: int = 3, n_failed: int = 1, status: dict | None = None,
                  calibration: dict | None = None, figures: tuple[str, ...] = ("pareto.png",),
                  heap_side: bool = True) -> Path:
    """A campaign folder: a run store with ``n_done`` done runs (angle 30 + i degrees,
    mu_r 0.1 i, seed 100 + i, wall 1.5 s, stage "screening") and ``n_failed`` failed ones;
    optional status.json / calibration.json, figure PNGs and a heap_side.png per done run."""
    d.mkdir(parents=True, exist_ok=True)
    with RunStore(d / "runs.sqlite") as store:
        for i in range(n_done):
            k = key(i)
            out = d / "runs" / k[:16]
            out.mkdir(parents=True, exist_ok=True)
            if heap_side:
                tiny_png(out / "heap_side.png", 10 * i)
            store.mark_running(k, parameters={"mu_r": 0.1 * i, "seed": 100 + i},
                               config={"i": i}, code_version="t", stage="screening",
                               out_dir=str(out))
            store.mark_done(k, {"responses": {"angle_deg": 30.0 + i}, "seed": 100 + i},
                            wall_time_s=1.5)
        for j in range(n_failed):
            k = key(100 + j)
            store.mark_failed(k, "the command exited with status 3\nmore", wall_time_s=0.5,
                              parameters={"mu_r": 0.9, "seed": 7}, config={"j": j},
                              code_version="t", stage="rsm")
    for f in figures:
        tiny_png(d / f, 200)
    if status is not None:
        (d / "status.json").write_text(json.dumps(status))
    if calibration is not None:
        (d / "calibration.json").write_text(json.dumps(calibration))
    return d


def dead_pid() -> int:
    """A pid that names no process now (a child that has exited and been reaped)."""
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)
    return pid
