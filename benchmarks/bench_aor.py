"""Benchmark: one 12-megapixel photo → angle of repose (target: under 1 s).

Renders a 4000 × 3000 synthetic heap photo (JPEG), then times
``demcal.aor.measure.measure_photo`` on it (read, grey, threshold, component,
contour, tilt, fit) — best and median of several runs — and writes the
``bench_aor.py`` section of ``benchmarks/RESULTS.md``. Also times
``heap_profile`` on a heap of ~40 000 spheres (4 azimuths).

    python benchmarks/bench_aor.py
"""

from __future__ import annotations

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
from demcal.aor.measure import measure_photo
from demcal.aor.synthetic import Scene, gaussian_profile, render_photo, save_photo, sphere_heap

SECTION = "bench_aor.py"


def _times(fn, n):
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def main() -> None:
    with tempfile.TemporaryDirectory() as d:
        photo = Path(d) / "heap_12mp.jpg"
        scene = Scene(width_px=4000, height_px=3000, mm_per_px=0.05, tilt_deg=2.0, seed=7,
                      supersample=1, extra={"heap_height_mm": 45.0})
        save_photo(photo, render_photo(gaussian_profile(45.0, 70.0), scene), quality=90)
        measure_photo(photo, base_diameter_mm=150.0)          # warm-up (imports, caches)
        t_photo = _times(lambda: measure_photo(photo, base_diameter_mm=150.0), 5)
        rec, _, _ = measure_photo(photo, base_diameter_mm=150.0)
        # The whole command, as a user runs it (interpreter start and imports included).
        cmd = [sys.executable, "-m", "demcal", "aor", "image", str(photo),
               "--base-diameter-mm", "150", "--json"]
        t_cli = _times(lambda: subprocess.run(cmd, check=True, capture_output=True), 3)
    c, r = sphere_heap(gaussian_profile(40.0, 65.0), 1e-3, 150.0, strays=10)
    heap_profile(c, r)
    t_heap = _times(lambda: heap_profile(c, r), 5)

    lines = [
        f"## {SECTION}",
        "",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()},"
        f" numpy {np.__version__}. Times are wall-clock seconds (best / median of 5).",
        "",
        "| case | best s | median s | target |",
        "|---|---:|---:|---|",
        f"| 12 MP JPEG photo (4000×3000) → AoR ({rec['angle_deg']:.2f}°) | {min(t_photo):.3f} |"
        f" {statistics.median(t_photo):.3f} | < 1 s |",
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
