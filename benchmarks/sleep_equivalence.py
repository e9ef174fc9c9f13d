"""Sleeping spheres, heap for heap (issue 34 item 3): the AoR test with and without sleep.

For a preset and a material (the presets' own, or the study campaign's 36° answer;
``dt_convergence.materials``) each seed runs once with ``run.sleep = false`` and once with
``run.sleep = true`` (settle stop, no trajectory), one run at a time in this process (set
``NUMBA_NUM_THREADS=1``, run it under ``nice``; two processes may take different seeds).
A run whose ``result.json`` is in ``RUNS/<preset>/<material>_<off|on>_s<seed>/`` is not
rerun. ``table`` then tests, per material, the issue's three conditions:

- the mean Gaussian angles of the two arms differ by less than their combined standard
  error √(SE_on² + SE_off²) (the issue's rule), with Welch's t-test's p beside it;
- the seed-to-seed sd with sleep is not smaller beyond chance: the one-sided F test
  P(F ≤ s_on²/s_off²) for F(n_on − 1, n_off − 1) must not fall below 5 %;
- the RMS distance between the two arms' mean profiles lies within what the seeds give:
  its permutation p (the share of the even splits of all the runs into two groups whose
  mean profiles lie at least as far apart) must not fall below 5 %.

``--off-from`` takes the sleep-off arm of seeds already run to 3 s by ``settle_rule.py``:
there the probe at the settle rule's hold (0.1 s) is the settle stop's heap bit for bit
(tests/test_repose_scene.py), and its angle is taken from the probe; its profile is the 3 s
heap's (within 0.006 mm of the probe's, docs/repose.md).

    NUMBA_NUM_THREADS=1 nice python benchmarks/sleep_equivalence.py run --preset paper \\
        --material study36 --seeds 1 2 3 --arms on --runs runs/sleep
    python benchmarks/sleep_equivalence.py table --preset paper --runs runs/sleep \\
        --off-from runs/settle_rule
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "src"))

#: the settle rule's hold (s): the probe of a 3 s run that is the settle stop
SETTLE_HOLD = 0.1


def run_config(preset: str, material: dict[str, float], seed: int, sleep: bool):
    """examples/repose_<preset>.toml ← the material ← seed, sleep; no trajectory."""
    from demcal.config.base import read_toml
    from demcal.config.repose import build_config

    sets = [f"{k}={v!r}" for k, v in material.items()]
    # the settle probes change nothing in the run (a probe is a copy of the state); they
    # give the settle rule on the spheres above the disc ("base" scope) on the same pours
    sets += [f"particles.seed={seed}", f"run.sleep={'true' if sleep else 'false'}",
             "run.settle_probes=[0.02, 0.05, 0.1]"]
    cfg = build_config(read_toml(ROOT / f"examples/repose_{preset}.toml"), sets=sets)
    return cfg.model_copy(update={"run": cfg.run.model_copy(update={"output_every": None})})


def run(args) -> None:
    from dt_convergence import materials

    from demcal.scenes.repose import run_repose

    mat = materials()[args.material]
    for seed in args.seeds:
        for arm in args.arms:
            out = args.runs / args.preset / f"{args.material}_{arm}_s{seed}"
            if (out / "result.json").is_file():
                print(f"{out.name}: done before", flush=True)
                continue
            t0, c0 = time.perf_counter(), time.process_time()
            res = run_repose(run_config(args.preset, mat, seed, arm == "on"), out)
            rec = json.loads((out / "result.json").read_text())
            saved = (rec.get("sleep") or {}).get("particle_steps_saved_fraction", 0.0)
            print(f"{out.name}: {res.angle_deg:.2f}° in {time.perf_counter() - t0:.0f} s wall, "
                  f"{time.process_time() - c0:.0f} CPU-s, engine {rec['engine_wall_time_s']:.0f} s, "
                  f"{saved * 100:.1f} % of particle-steps asleep", flush=True)


def _row_from_result(rec: dict) -> dict:
    return {"seed": rec["seed"], "angle_deg": rec["aor"]["angle_deg"],
            "r_squared": rec["aor"]["r_squared"], "hd_deg": rec["height_diameter_deg"],
            "profile": rec.get("profile"), "engine_s": rec["engine_wall_time_s"],
            "particle_steps": rec["particle_steps"], "time_s": rec["simulated_time_s"],
            "saved": (rec.get("sleep") or {}).get("particle_steps_saved_fraction", 0.0)}


def _row_from_probe(rec: dict) -> dict:
    p = next(p for p in rec["settle_probes"] if p["hold_s"] == SETTLE_HOLD)
    return {"seed": rec["seed"], "angle_deg": p["angle_deg"], "r_squared": p["r_squared"],
            "hd_deg": p["height_diameter_deg"], "profile": rec.get("profile"),
            "engine_s": p["engine_wall_time_s"], "particle_steps": p["particle_steps"],
            "time_s": p["time_s"], "saved": 0.0, "from_probe": True}


def arms(runs: Path, preset: str, material: str, off_from: Path | None) -> dict[str, list]:
    """{"off": [...], "on": [...]}: one row per seed (seed order)."""
    out: dict[str, dict[int, dict]] = {"off": {}, "on": {}}
    if off_from is not None:
        for path in sorted(off_from.glob(f"{material}_s*/result.json")):
            row = _row_from_probe(json.loads(path.read_text()))
            out["off"][row["seed"]] = row
    for arm in ("off", "on"):
        for path in sorted((runs / preset).glob(f"{material}_{arm}_s*/result.json")):
            row = _row_from_result(json.loads(path.read_text()))
            out[arm][row["seed"]] = row
    return {a: [rows[s] for s in sorted(rows)] for a, rows in out.items()}


def _mean_se(xs: list[float]) -> tuple[float, float]:
    return statistics.fmean(xs), statistics.stdev(xs) / math.sqrt(len(xs))


def profile_permutation_p(off: list, on: list) -> tuple[float, float]:
    """(RMS mm between the arms' mean profiles, its permutation p over the even splits)."""
    from demcal.aor.profile_compare import mean_profile, profile_rms_mm

    profiles = off + on
    n_off = len(off)

    def dist(a, b):
        return profile_rms_mm(mean_profile([profiles[i] for i in a]),
                              mean_profile([profiles[i] for i in b]))

    idx = range(len(profiles))
    observed = dist(range(n_off), range(n_off, len(profiles)))
    splits = [c for c in itertools.combinations(idx, n_off)]
    d = [dist(c, [i for i in idx if i not in c]) for c in splits]
    return observed, sum(x >= observed - 1e-12 for x in d) / len(d)


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def compare(off: list, on: list) -> dict:
    from scipy import stats

    # a heap the Gaussian method refuses has no angle (NaN): counted, left out of the tests
    a_off = [r["angle_deg"] for r in off if _finite(r["angle_deg"])]
    a_on = [r["angle_deg"] for r in on if _finite(r["angle_deg"])]
    m_off, se_off = _mean_se(a_off)
    m_on, se_on = _mean_se(a_on)
    se = math.hypot(se_off, se_on)
    f = statistics.variance(a_on) / statistics.variance(a_off)
    p_f = float(stats.f.cdf(f, len(a_on) - 1, len(a_off) - 1))
    welch = float(stats.ttest_ind(a_on, a_off, equal_var=False).pvalue)
    rms, p_prof = profile_permutation_p([r["profile"] for r in off if r["profile"]],
                                        [r["profile"] for r in on if r["profile"]])
    return {"n_off": len(off), "n_on": len(on), "refused_off": len(off) - len(a_off),
            "refused_on": len(on) - len(a_on), "mean_off": m_off, "se_off": se_off,
            "mean_on": m_on, "se_on": se_on, "diff": m_on - m_off, "se_diff": se,
            "within_se": abs(m_on - m_off) <= se, "welch_p": welch,
            "sd_off": statistics.stdev(a_off), "sd_on": statistics.stdev(a_on),
            "f_p": p_f, "f_ok": p_f >= 0.05, "profile_rms_mm": rms, "profile_p": p_prof,
            "profile_ok": p_prof >= 0.05,
            "saved": statistics.fmean(r["saved"] for r in on),
            "steps_ratio": (statistics.fmean(r["particle_steps"] for r in on)
                            / statistics.fmean(r["particle_steps"] for r in off)),
            "engine_ratio": _paired_engine_ratio(off, on)}


def _paired_engine_ratio(off: list, on: list) -> float:
    """Mean engine time with sleep over without, on the seeds whose two arms were both run
    by this script (a probe's engine time comes from a 3 s run under other load)."""
    by_seed = {r["seed"]: r for r in off if not r.get("from_probe")}
    pairs = [(by_seed[r["seed"]]["engine_s"], r["engine_s"]) for r in on if r["seed"] in by_seed]
    if not pairs:
        return math.nan
    return statistics.fmean(b for _, b in pairs) / statistics.fmean(a for a, _ in pairs)


def table(args) -> str:
    lines = ["| preset | material | seeds off / on | angle off ° (mean ± SE) | angle on ° | "
             "on − off ° (combined SE) | within SE | Welch p | sd off / on ° | F test p "
             "(sd on smaller) | mean-profile RMS mm (permutation p) | particle-steps asleep | "
             "engine time on / off (seeds run here) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for material in args.materials:
        a = arms(args.runs, args.preset, material, args.off_from)
        if len(a["off"]) < 2 or len(a["on"]) < 2:
            lines.append(f"| {args.preset} | {material} | {len(a['off'])} / {len(a['on'])} | "
                         "(too few runs) |" + " |" * 9)
            continue
        c = compare(a["off"], a["on"])
        lines.append(
            f"| {args.preset} | {material} | {c['n_off']} / {c['n_on']}"
            + (f" ({c['refused_off']} / {c['refused_on']} refused by the Gaussian method)"
               if c['refused_off'] or c['refused_on'] else "") + " | "
            f"{c['mean_off']:.2f} ± {c['se_off']:.2f} | {c['mean_on']:.2f} ± {c['se_on']:.2f} | "
            f"{c['diff']:+.2f} ({c['se_diff']:.2f}) | {'yes' if c['within_se'] else 'no'} | "
            f"{c['welch_p']:.2f} | {c['sd_off']:.2f} / {c['sd_on']:.2f} | {c['f_p']:.2f} "
            f"({'ok' if c['f_ok'] else 'smaller'}) | {c['profile_rms_mm']:.3f} "
            f"({c['profile_p']:.2f}) | {c['saved'] * 100:.1f} % | {c['engine_ratio']:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--preset", default="quick", choices=("quick", "mid", "paper"))
    r.add_argument("--material", default="preset", choices=("preset", "study36", "study43"))
    r.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    r.add_argument("--arms", nargs="+", default=["off", "on"], choices=("off", "on"))
    r.add_argument("--runs", type=Path, default=ROOT / "runs/sleep")
    t = sub.add_parser("table")
    t.add_argument("--preset", default="quick", choices=("quick", "mid", "paper"))
    t.add_argument("--materials", nargs="+", default=["preset", "study36"])
    t.add_argument("--runs", type=Path, default=ROOT / "runs/sleep")
    t.add_argument("--off-from", type=Path, default=None,
                   help="settle_rule.py's run folder: its 3 s runs' settle probes as the off arm")
    args = ap.parse_args(argv)
    if args.cmd == "run":
        run(args)
    else:
        print(table(args))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
