"""Heap for heap: the same pour in demcal and in LAMMPS with LAMMPS's JKR law (issue 10 item 4).

    python benchmarks/cross_lammps/heap_for_heap.py lammps --gamma 0.1 --seed 1   # one LAMMPS pour
    python benchmarks/cross_lammps/heap_for_heap.py demcal --gamma 0.1 --seed 1   # one demcal pour
    python benchmarks/cross_lammps/heap_for_heap.py report                         # measure all, write RESULTS.md

Each run writes ``runs/<engine>_g<γ>_s<seed>/`` (``final.npz``: final positions and radii;
``run.json``: time step, wall time, load, kinetic energy) beside this script; ``report``
measures every final state with demcal's estimator and compares the engines per γ: the
mean AoR (line fit, Gaussian, height/diameter) of each engine over its seeds, their
difference, and the seed-to-seed spread. The pour itself is described in ``pour.py``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent.parent / "src"))

RUNS = HERE / "runs"


def run_dir(engine: str, gamma: float, seed: int) -> Path:
    return RUNS / f"{engine}_g{gamma:g}_s{seed}"


def write_json(path: Path, obj) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(obj, indent=1) + "\n")
    tmp.replace(path)


def cmd_run(engine: str, gamma: float, seed: int, sets: list[str], tag: str,
            direct: bool = False) -> None:
    from pour import PourSpec

    changes = {}
    for item in sets:
        key, _, val = item.partition("=")
        if key not in PourSpec.__dataclass_fields__:
            sys.exit(f"error: --set {item}: no such PourSpec field")
        changes[key] = type(getattr(PourSpec(), key))(val)
    spec = PourSpec(**changes)
    out = run_dir(engine + tag, gamma, seed)
    if engine == "lammps":
        import lammps_side

        rec = lammps_side.run(spec, gamma, seed, out)
    else:
        import demcal_side

        rec = demcal_side.run(spec, gamma, seed, out, via_scene=not direct)
    import numpy as np

    from pour import measure, spec_dict

    with np.load(out / "final.npz") as d:
        rec["measurement"] = measure(d["position"], d["radius"])
    rec["spec"] = spec_dict(spec)
    write_json(out / "run.json", rec)
    m = rec["measurement"]
    print(f"{engine} γ={gamma:g} seed {seed}: line fit {m['line_fit_deg']:.2f}°, Gaussian "
          f"{m['gaussian_deg']:.2f}°, H/D {m['height_diameter_deg']:.2f}°, heap {m['n_heap']} "
          f"spheres, {rec['wall_s']:.0f} s wall, load {rec['load_end']:.1f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for eng in ("lammps", "demcal"):
        p = sub.add_parser(eng, help=f"one pour in {eng}")
        p.add_argument("--gamma", type=float, required=True, help="particle-particle γ (J/m²)")
        p.add_argument("--seed", type=int, required=True)
        p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                       help="change a PourSpec field (a variant; use with --tag)")
        p.add_argument("--tag", default="", help="suffix of the run folder's engine name")
        p.add_argument("--direct", action="store_true",
                       help="demcal: build with the Python API instead of the scene file")
    rp = sub.add_parser("report", help="measure all runs, compare, write RESULTS.md")
    rp.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    if args.cmd == "lammps":
        import lammps_side

        lammps_side.ensure_library_path()
    if args.cmd in ("lammps", "demcal"):
        cmd_run(args.cmd, args.gamma, args.seed, args.set, args.tag, args.direct)
    else:
        import report

        report.main(write=not args.no_write)


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
