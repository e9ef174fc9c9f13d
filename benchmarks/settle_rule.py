"""Is the settle stop the 3 s run's heap? (issue 34, item 1 and the hold time of item 3)

Each run is the paper preset (``examples/repose_paper.toml``) run to the study's literal
3 s (``run.stop_when_settled = false``) with ``run.settle_probes`` at several hold times:
the run records the heap that a settle stop with each hold would have ended with (a
probe is that stop's heap bit for bit: tests/test_repose_scene.py), measures it as the
run's own, and goes on. One run thus gives, for the same seed, the settle stop at every
hold and the 3 s heap, and what stopping there saves (particle-steps, engine time).

    NUMBA_NUM_THREADS=1 nice python benchmarks/settle_rule.py run --material preset --seeds 1 2 3
    python benchmarks/settle_rule.py table          # markdown (docs/repose.md, RESULTS.md)
    python benchmarks/settle_rule.py scope --runs runs/sleep/paper --seed-sd preset=0.78

Materials: ``preset`` (the preset's own) and the study campaign's answers ``study36`` and
``study43`` (docs/campaigns/study/calibration.json). The run folders go to
``runs/settle_rule/<material>_s<seed>/`` (``--runs``); a run whose result.json exists is
not run again. The table's rule (issue 34): a hold is accepted when every seed's
|probe − 3 s| of the Gaussian angle is within a quarter of the seed-to-seed sd of the 3 s
angles.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HOLDS = (0.02, 0.05, 0.1)
sys.path.insert(0, str(ROOT / "benchmarks"))


def run_config(material: dict[str, float], seed: int):
    """The paper preset ← the material ← seed, to 3 s, probes at ``HOLDS``, no trajectory."""
    from demcal.config.base import read_toml
    from demcal.config.repose import build_config

    sets = [f"{k}={v!r}" for k, v in material.items()]
    sets += [f"particles.seed={seed}", "run.stop_when_settled=false",
             f"run.settle_probes={list(HOLDS)!r}"]
    cfg = build_config(read_toml(ROOT / "examples/repose_paper.toml"), sets=sets)
    return cfg.model_copy(update={"run": cfg.run.model_copy(update={"output_every": None})})


def run(args) -> None:
    from dt_convergence import materials

    from demcal.scenes.repose import run_repose

    mats = materials()
    for seed in args.seeds:
        out = args.runs / f"{args.material}_s{seed}"
        if (out / "result.json").is_file():
            print(f"{out.name}: done before", flush=True)
            continue
        t0, c0 = time.perf_counter(), time.process_time()
        res = run_repose(run_config(mats[args.material], seed), out)
        print(f"{out.name}: {res.angle_deg:.2f}° in {time.perf_counter() - t0:.0f} s wall, "
              f"{time.process_time() - c0:.0f} CPU-s", flush=True)


def _fmt(v, spec=".2f"):
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def summary(runs: Path) -> dict:
    """{material: {"seeds": [...], "full": [...], "holds": {h: {...}}}} from the run folders."""
    out: dict = {}
    for path in sorted(runs.glob("*_s*/result.json")):
        rec = json.loads(path.read_text())
        mat = path.parent.name.rsplit("_s", 1)[0]
        m = out.setdefault(mat, {"runs": []})
        m["runs"].append(rec)
    for mat, m in out.items():
        runs_ = m["runs"]
        full = [r["aor"]["angle_deg"] for r in runs_]
        m["seeds"] = [r["seed"] for r in runs_]
        m["full_angle_deg"] = full
        m["seed_sd_deg"] = statistics.stdev(full) if len(full) > 1 else math.nan
        m["settled_time_s"] = [r["settled_time_s"] for r in runs_]
        m["engine_wall_time_s"] = [r["engine_wall_time_s"] for r in runs_]
        m["r_squared"] = [r["aor"]["r_squared"] for r in runs_]
        m["n_inserted"] = [r["n_inserted"] for r in runs_]
        holds = {}
        for h in HOLDS:
            probes = [next((p for p in r.get("settle_probes", [])
                            if p["hold_s"] == h and p.get("scope", "all") == "all"), None)
                      for r in runs_]
            if any(p is None for p in probes):
                continue
            d = [p["angle_deg"] - r["aor"]["angle_deg"] for p, r in zip(probes, runs_)]
            holds[h] = {
                "time_s": [p["time_s"] for p in probes],
                "diff_deg": d,
                "diff_hd_deg": [p["height_diameter_deg"] - r["height_diameter_deg"]
                                for p, r in zip(probes, runs_)],
                "rms_mm": [p["profile_rms_mm"] for p in probes],
                "r_squared": [p["r_squared"] for p in probes],
                "steps_fraction": [p["particle_steps"] / r["particle_steps"]
                                   for p, r in zip(probes, runs_)],
                "engine_fraction": [p["engine_wall_time_s"] / r["engine_wall_time_s"]
                                    for p, r in zip(probes, runs_)],
                "accepted": bool(all(abs(x) <= m["seed_sd_deg"] / 4 for x in d)),
            }
        m["holds"] = holds
        del m["runs"]
    return out


def table(runs: Path) -> str:
    s = summary(runs)
    lines = ["| material | seeds | 3 s angle ° (each) | seed sd ° | hold s | stop at s (each) | "
             "probe − 3 s, Gaussian ° (each) | probe − 3 s, H/D ° | profile RMS mm (max) | "
             "particle-steps of the 3 s run | engine time of the 3 s run | accepted (≤ sd/4) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for mat, m in s.items():
        for h, d in m["holds"].items():
            lines.append(
                f"| {mat} | {', '.join(map(str, m['seeds']))} | "
                f"{', '.join(_fmt(a) for a in m['full_angle_deg'])} | {_fmt(m['seed_sd_deg'])} | "
                f"{h:g} | {', '.join(_fmt(t) for t in d['time_s'])} | "
                f"{', '.join(_fmt(x, '+.3f') for x in d['diff_deg'])} | "
                f"{', '.join(_fmt(x, '+.3f') for x in d['diff_hd_deg'])} | "
                f"{_fmt(max((x for x in d['rms_mm'] if x is not None), default=None), '.3f')} | "
                f"{statistics.fmean(d['steps_fraction']) * 100:.1f} % | "
                f"{statistics.fmean(d['engine_fraction']) * 100:.1f} % | "
                f"{'yes' if d['accepted'] else 'no'} |")
    return "\n".join(lines)


def _stop_times(rec: dict, probe: dict) -> str:
    return f"{probe['time_s']:.2f}/{rec['simulated_time_s']:.2f}"


def scope_table(runs: Path, seed_sd: dict[str, float]) -> str:
    """The settle probes (each hold, the rule on all spheres and on the spheres above the
    disc, ``run.settle_scope = "base"``) against the run's own stop (the rule on all
    spheres, 0.1 s hold: the 3 s heap to 0.001°, above),
    from runs that stop once settled with probes (``sleep_equivalence.py``'s run folders,
    ``<material>_<off|on>_s<seed>``). ``seed_sd``: each material's seed-to-seed sd (°) of
    the settle stop's angle; a hold is accepted when every run's |probe − stop| is within
    a quarter of it."""
    rows: dict[tuple, list] = {}
    for path in sorted(runs.glob("*_s*/result.json")):
        rec = json.loads(path.read_text())
        mat, arm = path.parent.name.rsplit("_s", 1)[0].rsplit("_", 1)
        for p in rec.get("settle_probes", []):
            if "scope" in p:
                rows.setdefault((mat, arm, p["hold_s"], p["scope"]), []).append((rec, p))
    lines = ["| material | sleep | hold s | spheres watched | runs (seeds) | stop at s, probe / "
             "run (each) | probe − run, Gaussian ° (each) | H/D ° (each) | profile RMS mm (max) "
             "| particle-steps of the run's stop | accepted (≤ sd/4) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (mat, arm, hold, scope), rr in sorted(rows.items()):
        d = [p["angle_deg"] - r["aor"]["angle_deg"] for r, p in rr]
        dh = [p["height_diameter_deg"] - r["height_diameter_deg"] for r, p in rr]
        rms = [p["profile_rms_mm"] for _, p in rr if p["profile_rms_mm"] is not None]
        frac = statistics.fmean(p["particle_steps"] / r["particle_steps"] for r, p in rr)
        sd = seed_sd.get(mat, math.nan)
        ok = all(math.isfinite(x) and abs(x) <= sd / 4 for x in d)
        lines.append(
            f"| {mat} | {arm} | {hold:g} | {scope} | "
            f"{len(rr)} ({', '.join(str(r['seed']) for r, _ in rr)}) | "
            f"{', '.join(_stop_times(r, p) for r, p in rr)} | "
            f"{', '.join(_fmt(x, '+.3f') for x in d)} | {', '.join(_fmt(x, '+.3f') for x in dh)} | "
            f"{_fmt(max(rms, default=None), '.3f')} | {frac * 100:.1f} % | "
            f"{'yes' if ok else 'no'} (sd {sd:.2f}) |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the paper preset to 3 s with settle probes")
    r.add_argument("--material", default="preset", choices=("preset", "study36", "study43"))
    r.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    t = sub.add_parser("table", help="the markdown table of the runs")
    t.add_argument("--json", type=Path, help="also write the summary as JSON")
    sc = sub.add_parser("scope", help="the rule on the spheres above the disc, against the "
                                      "run's own stop (runs of sleep_equivalence.py)")
    sc.add_argument("--seed-sd", nargs="+", default=[],
                    help="material=sd (°), the settle stop's seed-to-seed sd")
    for p in (r, t, sc):
        p.add_argument("--runs", type=Path, default=ROOT / "runs/settle_rule")
    args = ap.parse_args(argv)
    if args.cmd == "run":
        run(args)
    elif args.cmd == "scope":
        print(scope_table(args.runs, {k: float(v) for k, v in
                                      (x.split("=") for x in args.seed_sd)}))
    else:
        print(table(args.runs))
        if args.json:
            args.json.write_text(json.dumps(summary(args.runs), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
