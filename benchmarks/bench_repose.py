"""Wall time of the DEM angle-of-repose test (quick and paper presets) and particle-steps/s.

    PYTHONPATH=src python benchmarks/bench_repose.py                     # quick + full paper (hours)
    PYTHONPATH=src python benchmarks/bench_repose.py --skip-paper        # quick only
    PYTHONPATH=src python benchmarks/bench_repose.py --paper-t-end 0.3   # quick + a truncated paper run

Particle-steps/s = Σ over steps of the spheres in the run (the factory adds them over
time) / the run's wall time. The quick preset runs twice: the first run includes numba
compilation (or loading its cache), the second is the figure. Writes the
``bench_repose.py`` section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from results import RESULTS, update_section  # benchmarks/results.py

from demcal.config.repose import build_config
from demcal.scenes.repose import run_repose

SECTION = "bench_repose.py"


def one(preset: str, sets: list[str], label: str) -> dict:
    cfg = build_config(preset=preset, sets=sets)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = run_repose(cfg, d)
        wall = time.perf_counter() - t0
        ps = json.loads((Path(d) / "result.json").read_text())["particle_steps"]
    rec = dict(label=label, n=res.n_particles, inserted=res.n_inserted, steps=res.steps,
               sim_t=res.simulated_time_s, stopped=res.stopped_because, wall=wall,
               aor=res.angle_deg, r2=res.r_squared, ps=ps, pss=ps / wall if wall > 0 else float("nan"))
    print(f"{label}: {rec['n']} particles ({rec['inserted']} inserted), {rec['steps']} steps, "
          f"{rec['sim_t']:.3f} s simulated ({rec['stopped']}), wall {wall:.1f} s, "
          f"{rec['pss']:.3g} particle-steps/s, AoR {rec['aor']:.2f}° (R² {rec['r2']:.3f})", flush=True)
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
    update_section(SECTION, "\n".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-paper", action="store_true", help="run the quick preset only")
    ap.add_argument("--paper-t-end", type=float, default=None,
                    help="stop the paper run at this simulated time (s) and extrapolate")
    ap.add_argument("--no-write", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    no_output = ["run.output_every=1000.0"]  # time the physics, not the VTU writer
    rows, notes = [], []
    rows.append(one("quick", no_output, "quick (first run: numba compile or cache load)"))
    rows.append(one("quick", no_output, "quick"))
    if args.skip_paper:
        notes.append("paper preset skipped (--skip-paper)")
    else:
        sets, label = list(no_output), "paper"
        if args.paper_t_end is not None:
            sets.append(f"run.t_end={args.paper_t_end}")
            label = f"paper (truncated at t = {args.paper_t_end} s)"
        r = one("paper", sets, label)
        rows.append(r)
        if args.paper_t_end is not None:
            steps_full = r["steps"] / r["sim_t"] * 3.0
            est = 60000 * 0.7 * steps_full / r["pss"]
            notes.append(f"paper run truncated at {args.paper_t_end} s ({r['inserted']} of 60 000 spheres in); "
                         f"a full 3 s run with ~70 % of 60 000 spheres in the run on average at this rate: "
                         f"~{est / 3600:.1f} h (extrapolated; the rate grows with the particle count)")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    notes.append("trajectory output off (output_every = 1000 s); wall times include building the scene and "
                 f"measuring the heap; load average {load:.1f} at the end"
                 + (" (other work shared the cores: provisional figures)" if load > (os.cpu_count() or 1) else ""))
    if not args.no_write:
        write_section(rows, notes)
        print(f"wrote the {SECTION} section of {RESULTS}")


if __name__ == "__main__":
    main()
