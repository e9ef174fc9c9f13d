"""Benchmark: one 12-megapixel photo → angle of repose (target: under 1 s).

Renders a 4000 × 3000 synthetic heap photo (JPEG), then times
``demcal.aor.photos.measure_one`` on it (read, segmentation, component, contour,
tilt, fit, warnings) — best and median of several runs — with the default
automatic segmentation (trials of both methods on a subsampled copy, the winner at
full resolution), and with each method forced (the colour background model in
L*a*b* refined at full resolution near the boundary). Writes the ``bench_aor.py``
section of ``benchmarks/RESULTS.md`` with the machine's load average. Also times
``heap_profile`` on a heap of ~40 000 spheres (4 azimuths).

    python benchmarks/bench_aor.py
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results import RESULTS, update_section  # benchmarks/results.py

import numpy as np

from demcal.aor import heap_profile
from demcal.aor.photos import PhotoOptions, measure_one
from demcal.aor.synthetic import Scene, gaussian_profile, render_photo, save_photo, sphere_heap

SECTION = "bench_aor.py"


def _times(fn, n):
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def _load() -> str:
    return "%.1f %.1f %.1f" % os.getloadavg() if hasattr(os, "getloadavg") else "n/a"


def main() -> None:
    load_before = _load()
    runs = {}
    with tempfile.TemporaryDirectory() as d:
        photo = Path(d) / "heap_12mp.jpg"
        scene = Scene(width_px=4000, height_px=3000, mm_per_px=0.05, tilt_deg=2.0, seed=7,
                      supersample=1, extra={"heap_height_mm": 45.0})
        save_photo(photo, render_photo(gaussian_profile(45.0, 70.0), scene), quality=90)
        for seg in ("auto", "gray", "background"):
            opts = PhotoOptions(base_diameter_mm=150.0, segmentation=seg)
            measure_one(photo, opts)                          # warm-up (imports, caches)
            t = _times(lambda: measure_one(photo, opts), 5)
            runs[seg] = (t, measure_one(photo, opts).record)
        # The whole command, as a user runs it (interpreter start and imports included).
        cmd = [sys.executable, "-m", "demcal", "aor", "image", str(photo),
               "--base-diameter-mm", "150", "--json"]
        t_cli = _times(lambda: subprocess.run(cmd, check=True, capture_output=True), 3)
    c, r = sphere_heap(gaussian_profile(40.0, 65.0), 1e-3, 150.0, strays=10)
    heap_profile(c, r)
    t_heap = _times(lambda: heap_profile(c, r), 5)
    load_after = _load()

    lines = [
        f"## {SECTION}",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, numpy {np.__version__}; "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. Load average (1, 5, 15 min) "
        f"{load_before} before, {load_after} after: the machine was shared, so these are "
        "upper bounds. Times are wall-clock seconds (best / median of 5).",
        "",
        "| case | best s | median s | target |",
        "|---|---:|---:|---|",
    ]
    names = {"auto": "default: automatic segmentation", "gray": "`--segmentation gray`",
             "background": "`--segmentation background` (L*a*b* model)"}
    for seg, (t, rec) in runs.items():
        lines.append(f"| 12 MP JPEG (4000×3000) → AoR, {names[seg]}: {rec['angle_deg']:.2f}°, "
                     f"used {rec['segmentation']['method']} | {min(t):.3f} | "
                     f"{statistics.median(t):.3f} | < 1 s |")
    lines += [
        f"| `demcal aor image` on it, whole process | {min(t_cli):.3f} |"
        f" {statistics.median(t_cli):.3f} | — |",
        f"| heap_profile, {c.shape[0]} spheres, 4 azimuths | {min(t_heap):.3f} |"
        f" {statistics.median(t_heap):.3f} | — |",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    update_section(SECTION, text)


if __name__ == "__main__":
    main()
