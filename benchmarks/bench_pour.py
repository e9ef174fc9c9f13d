"""What the engine restarts of the old factory cost: the quick preset's AoR, one engine run
per pour (native insertion) against a restart per 10 ms batch, 3 seeds, γ = 0.05 and 0.2.

    PYTHONPATH=src python benchmarks/bench_pour.py                           # this tree only
    git worktree add /tmp/restart 86ce61c                                   # the last restart-per-batch code
    PYTHONPATH=src python benchmarks/bench_pour.py --other /tmp/restart/src --other-label restart

Each run is a subprocess with ``PYTHONPATH`` set to the tree it measures (this one, and
``--other`` if given); the heaps are measured by *this* tree's ``measure_heap`` from each
run's ``final_state.npz``, so the comparison is of the pours, not of the estimators. Writes
the ``bench_pour.py`` section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from results import RESULTS, update_section  # benchmarks/results.py

from demcal.config.repose import build_config
from demcal.scenes.repose import heap_selection, measure_heap

SECTION = "bench_pour.py"
HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
GAMMAS = (0.05, 0.2)
SEEDS = (1, 2, 3)
_RUN = """
import json, sys, time
from demcal.config.repose import build_config
from demcal.scenes.repose import run_repose
t0 = time.perf_counter()
cfg = build_config(preset="quick", sets=sys.argv[2:])
run_repose(cfg, sys.argv[1])
rec = json.load(open(sys.argv[1] + "/result.json"))
print(json.dumps(dict(wall=time.perf_counter() - t0, engine_runs=rec.get("engine_runs"),
                      stopped=rec["stopped_because"], t=rec["simulated_time_s"])))
"""


def one(src: Path, label: str, gamma: float, seed: int) -> dict:
    sets = [f"particles.seed={seed}", f"particle_particle.surface_energy={gamma}",
            "run.output_every=1000.0"]
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as d:
        proc = subprocess.run([sys.executable, "-c", _RUN, d, *sets], env=env, capture_output=True,
                              text=True, check=True)
        info = json.loads(proc.stdout.strip().splitlines()[-1])
        final = np.load(Path(d) / "final_state.npz")
        c, r = final["position"], final["radius"]
    cfg = build_config(preset="quick", sets=sets)
    on, _ = heap_selection(cfg, c, r)
    m = measure_heap(c[on], r[on], pixel_mm=cfg.measurement.pixel_mm, disc_diameter=cfg.disc.diameter)
    rec = dict(code=label, gamma=gamma, seed=seed, shape=m.heap_shape,
               angle=m.fit.angle_deg if m.fit else float("nan"),
               r2=m.fit.r_squared if m.fit else float("nan"), hd=m.height_diameter_deg,
               line=m.line_fit.angle_deg if m.line_fit else float("nan"), **info)
    print(json.dumps(rec), flush=True)
    return rec


def _mean_sd(v: list[float]) -> str:
    a = np.asarray([x for x in v if np.isfinite(x)])
    if a.size == 0:
        return "—"
    return f"{a.mean():.1f} ± {a.std(ddof=1):.1f}" if a.size > 1 else f"{a.mean():.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", type=Path, help="src/ of another tree to compare (e.g. the restart code)")
    ap.add_argument("--other-label", default="other")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("--gammas", type=float, nargs="+", default=list(GAMMAS))
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    trees = [(SRC, "insertion")] + ([(args.other, args.other_label)] if args.other else [])
    rows = [one(src, label, g, s) for src, label in trees for g in args.gammas for s in args.seeds]
    load = os.getloadavg()[0]
    lines = [f"## {SECTION}", "",
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; quick preset, one numba thread "
             f"per run; heaps measured by this tree's measure_heap; load average {load:.1f} at the end"
             + (" (shared machine: wall times provisional)" if load > (os.cpu_count() or 1) else "") + ".",
             "", "| pour | γ J/m² | seed | engine runs | heap_shape | Gaussian ° | R² | H/D ° | line fit ° | simulated s | wall s |",
             "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['code']} | {r['gamma']} | {r['seed']} | {r['engine_runs']} | {r['shape']} | "
                     f"{r['angle']:.2f} | {r['r2']:.3f} | {r['hd']:.2f} | {r['line']:.2f} | {r['t']:.3f} | "
                     f"{r['wall']:.1f} |")
    lines += ["", "| pour | γ J/m² | Gaussian ° (mean ± sd) | H/D ° | line fit ° |", "|---|---:|---|---|---|"]
    for _, label in trees:
        for g in args.gammas:
            sel = [r for r in rows if r["code"] == label and r["gamma"] == g]
            lines.append(f"| {label} | {g} | {_mean_sd([r['angle'] for r in sel])} | "
                         f"{_mean_sd([r['hd'] for r in sel])} | {_mean_sd([r['line'] for r in sel])} |")
    if not args.no_write:
        update_section(SECTION, "\n".join(lines) + "\n")
        print(f"wrote the {SECTION} section of {RESULTS}")


if __name__ == "__main__":
    main()
