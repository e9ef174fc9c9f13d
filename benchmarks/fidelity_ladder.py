"""The scale ladder of issue 22: the same parameter sets at the quick, mid and paper presets.

For each parameter set, preset and seed it runs ``demcal repose examples/repose_<preset>.toml``
(one process at a time, all cores) and records the Gaussian AoR, the height/diameter angle,
the line-fit angle, the heap's shape and the wall time. It resumes: a run whose
``result.json`` exists is read, not rerun, so the ladder may be run in parts.

    python benchmarks/fidelity_ladder.py --levels quick mid paper --out runs/ladder
    python benchmarks/fidelity_ladder.py --table --out runs/ladder   # markdown for docs/fidelity.md

``--campaign DIR`` adds the answers (verified or not) of a finished multi-fidelity campaign
(``DIR/calibration.json``) as sets named after their targets; their paper rows are the
campaign's own verification runs (3 seeds at the paper preset, read from ``DIR/runs``), so
only their cheap levels are run here:

    python benchmarks/fidelity_ladder.py --campaign docs/campaigns/study --sets C --levels quick mid paper

The rows go to ``OUT/ladder.csv`` (rewritten atomically after every run).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Parameter sets over the study's box (docs/design.md §4 ranges), ρ = 1500 kg/m³:
#: a free-flowing one (Bo 0), the presets' own material (Bo 3.8) and two cohesive ones.
SETS: dict[str, dict[str, float]] = {
    "A": {"particle_particle.static_friction": 0.4, "particle_particle.rolling_friction": 0.05,
          "particle_particle.surface_energy": 0.0},
    "B": {"particle_particle.static_friction": 0.6, "particle_particle.rolling_friction": 0.1,
          "particle_particle.surface_energy": 0.05},
    "C": {"particle_particle.static_friction": 0.9, "particle_particle.rolling_friction": 0.15,
          "particle_particle.surface_energy": 0.2},
    # the study campaign's paper-scale run nearest its 36.38° target (round 4: 35.1°), a
    # cohesive set (Bo 11.5) that makes a Gaussian heap at the paper scale, as C does not
    "D": {"particle_particle.static_friction": 0.27687981464610145,
          "particle_particle.rolling_friction": 0.03935313510266408,
          "particle_particle.surface_energy": 0.15033286561159},
}
SEEDS = (1, 2, 3)
FIELDS = ["level", "set", "seed", "angle_deg", "r_squared", "height_diameter_deg",
          "line_fit_deg", "heap_shape", "n_heap", "bond_pp", "wall_time_s", "cpu_s", "refused"]


def campaign_sets(folder: Path) -> tuple[dict[str, dict[str, float]], dict[str, list[Path]]]:
    """The answers of a multi-fidelity campaign, verified or not (the ladder asks how the
    angle moves with scale, not whether the answer held): {target: {key: value}}, and each
    answer's verification runs at the top level (their result.json files)."""
    cal = json.loads((folder / "calibration.json").read_text())
    key_of = {f["name"]: f["key"] for f in cal["factors"]}
    mf = cal["multifidelity"]
    top = mf["levels"][-1]["name"]
    sets, runs = {}, {}
    for sol in cal.get("solutions") or []:
        name = sol["target"]
        sets[name] = {key_of[n]: float(v) for n, v in sol["factors"].items()}
        group = [r for r in mf["runs"] if r["kind"] == "verification" and r["target"] == name
                 and r["level"] == top and r["factors"] == sol["factors"]]
        runs[name] = [folder / "runs" / r["run_key"] / "result.json" for r in group]
    return sets, runs


def row_of(level: str, name: str, seed: int, result: Path) -> dict:
    """One ladder row from a run's result.json."""
    r = json.loads(result.read_text())
    cpu = result.parent / "cpu_s.txt"
    aor = r.get("aor") or {}
    lf = r.get("line_fit")
    return {"level": level, "set": name, "seed": seed, "angle_deg": aor.get("angle_deg"),
            "r_squared": aor.get("r_squared"), "height_diameter_deg": r.get("height_diameter_deg"),
            "line_fit_deg": lf.get("angle_deg") if isinstance(lf, dict) else r.get("line_fit_deg"),
            "heap_shape": r.get("heap_shape"),
            "n_heap": r.get("n_heap"), "bond_pp": (r.get("bond_number") or {}).get("particle_particle"),
            "wall_time_s": r.get("wall_time_s"),
            "cpu_s": float(cpu.read_text()) if cpu.exists() else None, "refused": aor.get("refused") or ""}


def parse_level(level: str) -> tuple[str, float | None, str]:
    """A level's preset, coarse-graining factor and cohesion rule: ``paper`` → the paper
    preset; ``paper-cg2`` → the paper preset with spheres twice as large by the Bond-number
    rule; ``paper-cg2-bulk`` → by the bulk-cohesion rule (``coarse_grain.py``)."""
    preset, *rest = level.split("-")
    if not rest:
        return preset, None, "bond"
    if not rest[0].startswith("cg") or len(rest) > 2 or (len(rest) == 2 and rest[1] not in ("bond", "bulk")):
        raise SystemExit(f"level {level!r}: expected PRESET, PRESET-cgK or PRESET-cgK-bulk")
    return preset, float(rest[0][2:]), rest[1] if len(rest) == 2 else "bond"


def level_sets(level: str, sets: list[str]) -> tuple[Path, list[str]]:
    """The config file and the ``--set`` list of one run at ``level``."""
    preset, k, rule = parse_level(level)
    toml = ROOT / f"examples/repose_{preset}.toml"
    if k is None:
        return toml, sets
    from coarse_grain import coarse_sets   # benchmarks/ is the script's folder

    from demcal.config.base import read_toml
    from demcal.config.repose import build_config

    fine = build_config(read_toml(toml), sets=sets).model_dump(mode="json")
    return toml, sets + coarse_sets(fine, k, rule)  # type: ignore[arg-type]


def run_one(level: str, name: str, seed: int, out: Path) -> dict:
    """One AoR test (resumed from its result.json when it exists)."""
    run_dir = out / level / f"{name}_s{seed}"
    result = run_dir / "result.json"
    if not result.exists():
        toml, sets = level_sets(level, [f"{k}={v}" for k, v in SETS[name].items()] + [f"particles.seed={seed}"])
        cmd = [sys.executable, "-m", "demcal", "repose", str(toml), "--out", str(run_dir)]
        for s in sets:
            cmd += ["--set", s]
        t0 = time.perf_counter()
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            _, stderr = proc.communicate()
        finally:   # the run dies with the ladder (SIGTERM is made an exit in main)
            if proc.poll() is None:
                proc.terminate()
                proc.wait()
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        wall = time.perf_counter() - t0
        # CPU-seconds of the run's process (start-up included): on a shared machine the
        # wall time is the load's, the CPU time the run's own
        (run_dir / "cpu_s.txt").write_text(f"{c1.ru_utime - c0.ru_utime + c1.ru_stime - c0.ru_stime:.2f}\n")
        if not result.exists():
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "failed.txt").write_text(stderr[-4000:])
            return {"level": level, "set": name, "seed": seed, "refused": f"exit {proc.returncode}",
                    "wall_time_s": round(wall, 1)}
    return row_of(level, name, seed, result)


def write_rows(rows: list[dict], out: Path) -> None:
    tmp = out / "ladder.csv.tmp"
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, FIELDS)
        w.writeheader()
        for row in rows:
            w.writerow({k: row.get(k) for k in FIELDS})
    os.replace(tmp, out / "ladder.csv")


def _f(v, fmt="{:.1f}") -> str:
    return "—" if v in (None, "") else fmt.format(float(v))


def table(out: Path) -> str:
    """The ladder as markdown: one row per (set, level), the seeds' angles, mean ± sd, time."""
    rows = list(csv.DictReader((out / "ladder.csv").open()))
    lines = ["| set | level | Gaussian AoR, 3 seeds (°) | mean ± sd (°) | H/D (°) mean | "
             "line fit (°) mean | wall time per run (s) | CPU per run (s) |", "|---|---|---|---|---|---|---|---|"]
    for name in dict.fromkeys(r["set"] for r in rows):
        levels = ["quick", "mid", "paper"]
        levels += sorted({r["level"] for r in rows} - set(levels))
        for level in levels:
            rs = [r for r in rows if r["set"] == name and r["level"] == level]
            if not rs:
                continue
            ang = [float(r["angle_deg"]) for r in rs if r["angle_deg"]]
            hd = [float(r["height_diameter_deg"]) for r in rs if r["height_diameter_deg"]]
            lf = [float(r["line_fit_deg"]) for r in rs if r["line_fit_deg"]]
            wt = [float(r["wall_time_s"]) for r in rs if r["wall_time_s"]]
            cp = [float(r["cpu_s"]) for r in rs if r.get("cpu_s")]
            # a refused heap by its shape (dome, tower), not a dash
            seeds = " / ".join(_f(r["angle_deg"]) if r["angle_deg"] else (r.get("heap_shape") or "—")
                               for r in sorted(rs, key=lambda r: int(r["seed"])))
            ms = (f"{statistics.mean(ang):.1f} ± {statistics.stdev(ang):.1f}" if len(ang) > 1
                  else _f(ang[0] if ang else None))
            lines.append(f"| {name} | {level} | {seeds} | {ms} | "
                         f"{_f(statistics.mean(hd) if hd else None)} | "
                         f"{_f(statistics.mean(lf) if lf else None)} | "
                         f"{_f(statistics.median(wt) if wt else None, '{:.0f}')} | "
                         f"{_f(statistics.median(cp) if cp else None, '{:.0f}')} |")
    return "\n".join(lines)


def main() -> None:
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))   # so that run_one's finally runs
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", nargs="+", default=["quick", "mid", "paper"])
    ap.add_argument("--sets", nargs="+", default=["A", "B", "C"])
    ap.add_argument("--seeds", nargs="+", type=int, default=list(SEEDS))
    ap.add_argument("--out", type=Path, default=ROOT / "runs/ladder")
    ap.add_argument("--table", action="store_true", help="print the markdown table and stop")
    ap.add_argument("--campaign", type=Path, help="add a finished multi-fidelity campaign's answers")
    a = ap.parse_args()
    top_runs: dict[str, list[Path]] = {}
    if a.campaign:
        extra, top_runs = campaign_sets(a.campaign)
        SETS.update(extra)
        a.sets = list(dict.fromkeys([*a.sets, *extra]))
    a.out.mkdir(parents=True, exist_ok=True)
    if a.table:
        print(table(a.out))
        return
    rows = list(csv.DictReader((a.out / "ladder.csv").open())) if (a.out / "ladder.csv").exists() else []
    done = {(r["level"], r["set"], int(r["seed"])) for r in rows if not r.get("refused", "").startswith("exit")}
    rows = [r for r in rows if (r["level"], r["set"], int(r["seed"])) in done]
    # seeds outermost: a ladder stopped part-way still has every set at every level started
    for name, results in top_runs.items():   # the campaign's own paper rows, its seeds
        if "paper" not in a.levels:
            continue
        rows = [r for r in rows if not (r["level"] == "paper" and r["set"] == name)]
        for result in results:
            rows.append(row_of("paper", name, json.loads(result.read_text()).get("seed"), result))
        write_rows(rows, a.out)
    for level in a.levels:
        for seed in a.seeds:
            for name in a.sets:
                if (level, name, seed) in done or (level == "paper" and name in top_runs):
                    continue
                t0 = time.time()
                row = run_one(level, name, seed, a.out)
                rows.append(row)
                write_rows(rows, a.out)
                print(f"{time.strftime('%H:%M:%S')} {level} {name} seed {seed}: "
                      f"{row.get('angle_deg')} ({time.time() - t0:.0f} s, load "
                      f"{os.getloadavg()[0]:.1f})", flush=True)


if __name__ == "__main__":
    main()
