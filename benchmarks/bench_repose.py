"""Wall time of the DEM angle-of-repose test (quick and paper presets) and particle-steps/s.

    PYTHONPATH=src python benchmarks/bench_repose.py               # quick + paper (paper is long)
    PYTHONPATH=src python benchmarks/bench_repose.py --skip-paper  # quick only
    PYTHONPATH=src python benchmarks/bench_repose.py --paper-t-end 0.2   # a truncated paper run

Particle-steps/s = Σ over steps of the particles still in the run / engine wall time
(estimated as steps × (start count + end count) / 2). Writes the ``bench_repose.py`` section of
benchmarks/RESULTS.md. The first run includes numba compilation (reported separately:
the quick preset is run twice and the second, warm, run is the figure).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import tempfile
import time
from pathlib import Path

from demcal.config.repose import build_config
from demcal.scenes.repose import run_repose

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"
SECTION = "bench_repose.py"


def one(preset: str, sets: list[str], label: str) -> dict:
    cfg = build_config(preset=preset, sets=sets)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = run_repose(cfg, d)
        wall = time.perf_counter() - t0
    n_mean = (res.n_particles + res.n_heap + res.n_in_funnel) / 2

    rec = dict(label=label, n=res.n_particles, steps=res.steps, sim_t=res.simulated_time_s,
               stopped=res.stopped_because, wall=wall, aor=res.angle_deg, r2=res.r_squared,
               pss=res.steps * n_mean / wall if wall > 0 else float("nan"))
    print(f"{label}: {rec['n']} particles, {rec['steps']} steps, {rec['sim_t']:.3f} s simulated "
          f"({rec['stopped']}), wall {wall:.1f} s, {rec['pss']:.3g} particle-steps/s, "
          f"AoR {rec['aor']:.2f}° (R² {rec['r2']:.3f})", flush=True)
    return rec


def write_section(rows: list[dict], notes: list[str]) -> None:
    lines = [f"## {SECTION}", "",
             f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs visible, "
             f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'default')}; "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.", "",
             "| run | particles | steps | simulated s | stopped | wall s | particle-steps/s | AoR ° | R² |",
             "|---|---:|---:|---:|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['n']} | {r['steps']} | {r['sim_t']:.3f} | {r['stopped']} | "
                     f"{r['wall']:.1f} | {r['pss']:.3g} | {r['aor']:.2f} | {r['r2']:.3f} |")
    lines += [""] + [f"- {n}" for n in notes] + [""]
    text = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n\n"
    pat = re.compile(rf"^## {re.escape(SECTION)}\n.*?(?=^## |\Z)", re.S | re.M)
    block = "\n".join(lines) + "\n"
    text = pat.sub(block, text) if pat.search(text) else text.rstrip("\n") + "\n\n" + block
    RESULTS.write_text(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-paper", action="store_true", help="run the quick preset only")
    ap.add_argument("--paper-t-end", type=float, default=None,
                    help="stop the paper run at this simulated time (s) instead of settled/3 s")
    ap.add_argument("--no-write", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    no_output = ["run.output_every=1000.0"]  # time the physics, not the VTU writer
    rows, notes = [], []
    cold = one("quick", no_output, "quick (cold: includes numba compilation)")
    rows.append(cold)
    rows.append(one("quick", no_output, "quick"))
    if not args.skip_paper:
        sets = list(no_output)
        label = "paper"
        if args.paper_t_end is not None:
            sets.append(f"run.t_end={args.paper_t_end}")
            label = f"paper (truncated at t = {args.paper_t_end} s)"
        rows.append(one("paper", sets, label))
    else:
        notes.append("paper preset skipped (--skip-paper)")
    notes.append("trajectory output off (output_every = 1000 s); the wall time includes building the "
                 "scene and measuring the heap")
    if not args.no_write:
        write_section(rows, notes)
        print(f"wrote the {SECTION} section of {RESULTS}")


if __name__ == "__main__":
    main()
