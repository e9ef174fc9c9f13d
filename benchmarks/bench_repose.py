"""Wall time of the DEM angle-of-repose test (quick and paper presets) and particle-steps/s.

    PYTHONPATH=src python benchmarks/bench_repose.py                     # quick + full paper (hours)
    PYTHONPATH=src python benchmarks/bench_repose.py --skip-paper        # quick only
    PYTHONPATH=src python benchmarks/bench_repose.py --paper-t-end 0.3   # quick + a truncated paper run
    PYTHONPATH=src python benchmarks/bench_repose.py --paper-from DIR    # quick + a paper run done by hand

Particle-steps/s = Σ over steps of the spheres in the run (the factory adds them over
time) / the run's wall time. The quick preset runs twice: the first run includes numba
compilation (or loading its cache), the second is the figure. ``--paper-from DIR`` takes the
paper row from a finished ``demcal repose ... --preset paper --out DIR`` (its ``result.json``;
wall time = the run's) and copies its ``heap_side.png`` to ``docs/repose_paper_heap_side.png``.
Writes the ``bench_repose.py`` section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

from results import RESULTS, update_section  # benchmarks/results.py

from demcal.config.repose import build_config
from demcal.dem.simulation import PHASES as PROFILE_PHASES
from demcal.scenes.repose import run_repose

SECTION = "bench_repose.py"


def _row(label: str, rec: dict, wall: float) -> dict:
    """A table row from a run's result.json record."""
    nan = float("nan")
    num = lambda v: nan if v is None else float(v)  # noqa: E731 (null in JSON: no value)
    line = rec.get("line_fit") or {}
    fb = rec.get("fallback") or {}
    row = dict(label=label, n=rec["n_particles"], inserted=rec["n_inserted"], steps=rec["steps"],
               sim_t=rec["simulated_time_s"], stopped=rec["stopped_because"], wall=wall,
               aor=num(rec["aor"]["angle_deg"]), r2=num(rec["aor"]["r_squared"]),
               hd=num(rec.get("height_diameter_deg")), line=num(line.get("angle_deg")),
               shape=rec.get("heap_shape", "?"), runs=rec.get("engine_runs"),
               fallback=num(fb.get("angle_deg")), ps=rec["particle_steps"],
               pss=rec["particle_steps"] / wall if wall > 0 else nan,
               profile=rec.get("engine_profile_s") or {})
    print(f"{label}: {row['n']} particles ({row['inserted']} inserted), {row['steps']} steps, "
          f"{row['sim_t']:.3f} s simulated ({row['stopped']}), wall {wall:.1f} s, "
          f"{row['pss']:.3g} particle-steps/s, {row['runs']} engine run(s), heap_shape {row['shape']}, "
          f"AoR {row['aor']:.2f}° (R² {row['r2']:.3f}), H/D {row['hd']:.2f}°, line fit {row['line']:.2f}°",
          flush=True)
    return row


def one(preset: str, sets: list[str], label: str) -> dict:
    cfg = build_config(preset=preset, sets=sets)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run_repose(cfg, d)
        wall = time.perf_counter() - t0
        rec = json.loads((Path(d) / "result.json").read_text())
    return _row(label, rec, wall)


def from_run(out_dir: Path, label: str, copy_png: bool = True) -> dict:
    """The row of a finished run (its own wall time), and its heap_side.png into docs/."""
    rec = json.loads((out_dir / "result.json").read_text())
    if copy_png:
        docs = Path(__file__).resolve().parents[1] / "docs"
        shutil.copyfile(out_dir / "heap_side.png", docs / "repose_paper_heap_side.png")
    return _row(label, rec, float(rec["wall_time_s"]))


def write_section(rows: list[dict], notes: list[str]) -> None:
    lines = [f"## {SECTION}", "",
             f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs visible, "
             f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'default')}; "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.", "",
             "| run | particles (fed) | steps | simulated s | stopped | engine runs | wall s | particle-steps/s "
             "| heap_shape | Gaussian AoR ° | R² | H/D ° | line fit ° |",
             "|---|---:|---:|---:|---|---:|---:|---:|---|---:|---:|---:|---:|"]
    f2 = lambda v, fmt: "—" if not math.isfinite(v) else format(v, fmt)  # noqa: E731
    for r in rows:
        lines.append(f"| {r['label']} | {r['n']} ({r['inserted']}) | {r['steps']} | {r['sim_t']:.3f} | "
                     f"{r['stopped']} | {r['runs']} | {r['wall']:.1f} | {r['pss']:.3g} | {r['shape']} | "
                     f"{f2(r['aor'], '.2f')} | {f2(r['r2'], '.3f')} | {f2(r['hd'], '.2f')} | "
                     f"{f2(r['line'], '.2f')} |")
    lines += [""] + [f"- {n}" for n in notes] + [""]
    lines += ["Where the wall time goes (`engine_profile_s` of each run's result.json: the "
              "engine's phases, `Simulation.timings`; the rest is the scene: building it, "
              "placing each batch in the funnel, the settled checks, measuring the heap):", "",
              "| run | " + " | ".join(PROFILE_PHASES) + " | rest of the run | wall s |",
              "|---|" + "---:|" * (len(PROFILE_PHASES) + 2)]
    for r in rows:
        if not r["profile"]:
            continue
        cells = [f"{r['profile'].get(k, 0.0):.1f} ({r['profile'].get(k, 0.0) / r['wall']:.0%})"
                 for k in PROFILE_PHASES]
        rest = r["wall"] - sum(r["profile"].get(k, 0.0) for k in PROFILE_PHASES)
        lines.append(f"| {r['label']} | " + " | ".join(cells)
                     + f" | {rest:.1f} ({rest / r['wall']:.0%}) | {r['wall']:.1f} |")
    lines.append("")
    update_section(SECTION, "\n".join(lines))



def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-paper", action="store_true", help="run the quick preset only")
    ap.add_argument("--paper-t-end", type=float, default=None,
                    help="stop the paper run at this simulated time (s) and extrapolate")
    ap.add_argument("--paper-from", type=Path, default=None,
                    help="take the paper row from this finished run's out dir instead of running it")
    ap.add_argument("--no-write", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    no_output = ["run.output_every=1000.0"]  # time the physics, not the VTU writer
    rows, notes = [], []
    rows.append(one("quick", no_output, "quick (first run: numba compile or cache load)"))
    rows.append(one("quick", no_output, "quick"))
    if args.paper_from is not None:
        r = from_run(args.paper_from, "paper (full run, by hand)", copy_png=not args.no_write)
        rows.append(r)
        notes.append(f"paper row from {args.paper_from}/result.json (its own wall time; "
                     f"run started by hand, see its config for the seed and NUMBA_NUM_THREADS); "
                     f"heap at the end: docs/repose_paper_heap_side.png")
    elif args.skip_paper:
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
