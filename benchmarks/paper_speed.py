"""The paper preset's wall time, before and after (issue 34's goals): one seed, variants.

Runs the AoR test at the paper preset (``examples/repose_paper.toml``) for one material
and seed, one variant after the other in this process, on ``--threads`` Numba threads, and
prints one row per variant: wall time, CPU time (all threads), engine time, particle-steps,
when it stopped, the Gaussian angle and R². Variants (``--variants``):

- ``3s``: the study's literal 3 s (``run.stop_when_settled = false``);
- ``stop``: the settle stop with a 0.1 s hold, no sleeping (the paper preset until 25 Dec);
- ``sleep``: ``stop`` with sleeping spheres (``run.sleep = true``);
- ``hold``: ``stop`` with a 0.02 s hold (``run.settled_hold_time = 0.02``);
- ``sleep+hold``: both (the paper preset since 25 Dec).

Run it on a quiet machine (the load is printed before and after); the kernels must be
compiled first (any earlier run of the engine in this checkout). The material is
``study36`` (the study campaign's 36° answer), ``study43`` or ``preset``.

    python benchmarks/paper_speed.py --material study36 --seed 987654 --threads 2 \\
        --variants stop sleep hold sleep+hold
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "src"))

VARIANTS = {   # every variant sets both keys, so that it means the same whatever the preset says
    "3s": ["run.stop_when_settled=false", "run.sleep=false", "run.settled_hold_time=0.1"],
    "stop": ["run.sleep=false", "run.settled_hold_time=0.1"],
    "sleep": ["run.sleep=true", "run.settled_hold_time=0.1"],
    "hold": ["run.sleep=false", "run.settled_hold_time=0.02"],
    "sleep+hold": ["run.sleep=true", "run.settled_hold_time=0.02"],
}


def run_variant(material: dict, seed: int, variant: str, out: Path) -> dict:
    from demcal.config.base import read_toml
    from demcal.config.repose import build_config
    from demcal.scenes.repose import run_repose

    sets = [f"{k}={v!r}" for k, v in material.items()] + [f"particles.seed={seed}"]
    cfg = build_config(read_toml(ROOT / "examples/repose_paper.toml"), sets=sets + VARIANTS[variant])
    cfg = cfg.model_copy(update={"run": cfg.run.model_copy(update={"output_every": None})})
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_repose(cfg, out)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rec = json.loads((out / "result.json").read_text())
    return {"variant": variant, "wall_s": wall, "cpu_s": cpu,
            "engine_s": rec["engine_wall_time_s"], "particle_steps": rec["particle_steps"],
            "stopped_at_s": rec["simulated_time_s"], "angle_deg": res.angle_deg,
            "r_squared": res.r_squared, "height_diameter_deg": res.height_diameter_deg,
            "asleep": (rec.get("sleep") or {}).get("particle_steps_saved_fraction", 0.0)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--material", default="study36", choices=("preset", "study36", "study43"))
    ap.add_argument("--seed", type=int, default=987654)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--variants", nargs="+", default=["stop", "sleep", "hold", "sleep+hold"],
                    choices=tuple(VARIANTS))
    ap.add_argument("--out", type=Path, default=None, help="keep the run folders here")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    import numba

    from dt_convergence import materials

    numba.set_num_threads(args.threads)
    mat = materials()[args.material]
    load0 = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = args.out or Path(tmp)
        for v in args.variants:
            rows.append(run_variant(mat, args.seed, v, base / f"{args.material}_{v}_s{args.seed}"))
            r = rows[-1]
            print(f"{v}: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} CPU-s, engine "
                  f"{r['engine_s']:.1f} s, stop at {r['stopped_at_s']:.3f} s, "
                  f"{r['angle_deg']:.2f}° (R² {r['r_squared']:.3f})", flush=True)
    load1 = os.getloadavg()
    print(f"\n{args.material}, seed {args.seed}, {args.threads} Numba thread(s); load average "
          f"(1, 5, 15 min) {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} before, "
          f"{load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} after\n")
    print("| variant | wall s | CPU s | engine s | particle-steps | stop at s | asleep | "
          "Gaussian ° (R²) | H/D ° |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---:|")
    for r in rows:
        print(f"| {r['variant']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['engine_s']:.1f} | "
              f"{r['particle_steps']:.3g} | {r['stopped_at_s']:.3f} | {r['asleep'] * 100:.1f} % | "
              f"{r['angle_deg']:.2f} ({r['r_squared']:.3f}) | {r['height_diameter_deg']:.2f} |")
    if args.json:
        args.json.write_text(json.dumps({"material": args.material, "seed": args.seed,
                                         "threads": args.threads, "load_before": load0,
                                         "load_after": load1, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
