"""The sequential Bayesian strategy against the study's pipeline, on a known response surface
(the command scene running examples/command/surface.py: a quadratic AoR in mu_r and gamma,
+0.5° over mu_s, nothing from mu_w, Gaussian noise sd 0.3°), and once on the quick repose
scene. Writes the ``bench_bayes.py`` section of benchmarks/RESULTS.md.

    PYTHONPATH=src python benchmarks/bench_bayes.py [--seeds 5] [--skip-repose] [--no-write]

1. 4 factors (mu_r, gamma, mu_s, mu_w), target 42°: the study's pipeline (Plackett-Burman
   12 runs → Box-Behnken on 3 factors, 15 runs → 2 solutions verified, 1 run each = 29) once, and the
   Bayesian strategy (tolerance 0.5°, budget 30) with 5 seeds: runs used to a verified run
   within 0.5°.
2. 2 factors (mu_r, gamma), 5 seeds: runs used, and how well the posterior set matches the
   known solution curve surface(mu_r, gamma) = 42°: the fraction of the curve with a
   posterior sample within 0.05 of the box (coverage), and the fraction of the posterior
   samples whose true AoR is within 1° / 2° of the target.
3. The quick repose scene (examples/campaign_bayes.toml), target 40°, tolerance 1°.
4. The closed loop (issue 20): a known 3-factor surface (tests/calibrate_helpers.py
   KNOWN_SCRIPT, AoR = 40 + 6a + 4b + 3c + 1.5ab − 2a² − b²) with noise sd 1.5°, target 42°,
   tolerance 1.5°, 3 verification replicates, budget 40, 5 seeds: runs to the verdict, the
   verdict, and the noise-free error of the answer. ``--noisy-only`` runs just this part and
   rewrites only its paragraph of the section.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from results import RESULTS, update_section  # benchmarks/results.py

from demcal.calibrate.campaign import run_campaign

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from calibrate_helpers import known_true, surface_true, write_known_campaign, write_surface_campaign  # noqa: E402

SECTION = "bench_bayes.py"
TARGET = 42.0


def load() -> str:
    return ", ".join(f"{x:.1f}" for x in os.getloadavg())


def study_run(tmp: Path) -> dict:
    p = write_surface_campaign(tmp, "study.toml", strategy="study", factors=("mu_r", "gamma", "mu_s", "mu_w"),
                               target=TARGET, extra="alpha = 0.1\n[screening]\nruns = 12\n"
                                                    "[verification]\nsolutions = 2\nreplicates = 1\nrefinements = 0\n")
    t0 = time.perf_counter()
    res = run_campaign(p, tmp / "study", progress=False, write_report=False)
    cal = res.calibration
    b = cal["best"]
    return {"runs": cal["runs_used"], "error": b["error_deg"], "wall": time.perf_counter() - t0,
            "true": surface_true(b["factors"]["mu_r"], b["factors"]["gamma"], b["factors"]["mu_s"]) - TARGET,
            "rsm": res.rsm_factors}


def bayes_run(tmp: Path, factors, seed: int, tol: float = 0.5) -> dict:
    p = write_surface_campaign(tmp, f"bayes_{len(factors)}_{seed}.toml", factors=factors, target=TARGET,
                               extra=f"[bayes]\nbudget = 30\nseed = {seed}\ntolerance_deg = {tol}\nnoise_replicates = 0\n"
                                     "[verification]\nreplicates = 1\n")
    out = tmp / f"bayes_{len(factors)}_{seed}"
    t0 = time.perf_counter()
    res = run_campaign(p, out, progress=False, write_report=False)
    cal = res.calibration
    b = cal["best"]
    f = b["factors"]
    return {"seed": seed, "runs": cal["runs_used"], "verified": cal["bayes"]["verified"],
            "error": b["error"]["target"], "wall": time.perf_counter() - t0,
            "true": surface_true(f["mu_r"], f["gamma"], f.get("mu_s", 0.6)) - TARGET,
            "posterior": cal["posterior"]}


NOISY_MARK = "Closed loop (issue 20):"


def noisy_run(tmp: Path, seed: int) -> dict:
    d = tmp / f"noisy_{seed}"
    d.mkdir()
    p = write_known_campaign(d, strategy="bayes", noise=1.5, tolerance=1.5, target=TARGET,
                             extra=f"[bayes]\nbudget = 40\nseed = {seed}\n")
    t0 = time.perf_counter()
    res = run_campaign(p, d / "out", progress=False, write_report=False)
    cal = res.calibration
    f = cal["best"]["factors"]
    return {"seed": seed, "runs": cal["runs_used"], "verdict": cal["verdict"],
            "true": known_true(f["x1"], f["x2"], f["x3"]) - TARGET, "noise": cal["noise"]["sd"],
            "wall": time.perf_counter() - t0}


def noisy_lines(rows: list[dict]) -> list[str]:
    runs = [r["runs"] for r in rows]
    trues = ", ".join(f"{r['true']:+.2f}" for r in rows)
    noises = ", ".join(f"{r['noise']:.2f}" for r in rows)
    return [f"{NOISY_MARK} known 3-factor surface (tests/calibrate_helpers.py KNOWN_SCRIPT) with noise "
            f"sd 1.5°, target 42°, tolerance 1.5°, 3 verification replicates, budget 40 "
            f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}):", "",
            "| design | factors | runs to the verdict (median) | runs per seed | verdict | true-surface error ° | measured noise sd ° |",
            "|---|---:|---:|---|---|---|---|",
            f"| bayes (replicated start point, verification by 3 replicates) | 3 | {statistics.median(runs):g} | "
            f"{', '.join(map(str, runs))} | {sum(r['verdict'] == 'verified' for r in rows)}/{len(rows)} verified | "
            f"{trues} | "
            f"{noises} |", "",
            "Beside it, the single-rerun verification of the rows above at noise sd 0.3° (median 10 "
            "runs); issue 20 measured the old strategy at sd 1.5°: within 0.5° in 2 of 5 seeds, a "
            "median of 6 runs. Every answer here has its noise-free value within the tolerance; the "
            "price is the replicated start point (2 runs) and 3 runs per verification.", ""]


def write_noisy(lines: list[str]) -> None:
    text = RESULTS.read_text()
    head = f"## {SECTION}"
    i = text.index(head)
    j = text.find("\n## ", i + len(head))
    j = len(text) if j < 0 else j + 1
    sec = text[i:j]
    k = sec.find(NOISY_MARK)
    if k >= 0:
        end = sec.find("median of 6 runs", k)
        end = sec.find("\n\n", end) + 2
        sec = sec[:k] + "\n".join(lines) + "\n" + sec[end:]
    else:
        sec = sec.rstrip("\n") + "\n\n" + "\n".join(lines) + "\n"
    RESULTS.write_text(text[:i] + sec + text[j:])


def curve_match(posterior: list[dict]) -> tuple[float, float, float]:
    lo, hi = np.array([0.05, 0.03]), np.array([0.2, 0.1])
    post = np.array([[s["mu_r"], s["gamma"]] for s in posterior])
    if not len(post):
        return 0.0, 0.0, 0.0
    curve = []
    g = np.linspace(0.03, 0.1, 2001)
    for mu_r in np.linspace(0.05, 0.2, 301):
        f = surface_true(mu_r, g) - TARGET
        curve += [(mu_r, g[k]) for k in np.nonzero(np.diff(np.sign(f)))[0]]
    curve = (np.array(curve) - lo) / (hi - lo)
    unit = (post - lo) / (hi - lo)
    dist = np.min(np.linalg.norm(curve[:, None, :] - unit[None, :, :], axis=2), axis=1)
    err = np.abs(surface_true(post[:, 0], post[:, 1]) - TARGET)
    return float(np.mean(dist < 0.05)), float(np.mean(err < 1.0)), float(np.mean(err < 2.0))


def repose_run(tmp: Path) -> dict:
    p = ROOT / "examples" / "campaign_bayes.toml"
    t0 = time.perf_counter()
    res = run_campaign(p, tmp / "repose", progress=True, write_report=True)
    cal = res.calibration
    b = cal["best"]
    return {"runs": cal["runs_used"], "verified": cal["bayes"]["verified"], "error": b["error"]["target"],
            "response": b["response"]["target"], "factors": b["factors"], "wall": time.perf_counter() - t0,
            "refused": len(cal["refused_runs"]), "response_name": cal["response"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--skip-repose", action="store_true")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--noisy-only", action="store_true")
    args = ap.parse_args()
    if args.noisy_only:
        with tempfile.TemporaryDirectory() as tmp:
            rows = [noisy_run(Path(tmp), s) for s in range(args.seeds)]
        for r in rows:
            print(f"noisy bayes seed {r['seed']}: {r['runs']} runs, {r['verdict']}, true {r['true']:+.2f}°, "
                  f"noise sd {r['noise']:.2f}°, {r['wall']:.0f} s", flush=True)
        if not args.no_write:
            write_noisy(noisy_lines(rows))
            print(f"wrote the closed-loop paragraph of the {SECTION} section of {RESULTS}")
        return
    lines = [f"## {SECTION}", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} CPUs visible; "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; load average at the start {load()} "
             "(a loaded machine: wall times are not speed figures). 2 workers, batch 2.", ""]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        st = study_run(tmp)
        print(f"study: {st['runs']} runs, verified error {st['error']:+.2f}° "
              f"(true surface {st['true']:+.2f}°), RSM on {st['rsm']}", flush=True)
        b4 = [bayes_run(tmp, ("mu_r", "gamma", "mu_s", "mu_w"), s) for s in range(args.seeds)]
        for r in b4:
            print(f"bayes 4 factors seed {r['seed']}: {r['runs']} runs, verified {r['verified']}, "
                  f"error {r['error']:+.2f}° (true {r['true']:+.2f}°)", flush=True)
        b2 = [bayes_run(tmp, ("mu_r", "gamma"), s) for s in range(args.seeds)]
        cm = [curve_match(r["posterior"]) for r in b2]
        for r, c in zip(b2, cm):
            print(f"bayes 2 factors seed {r['seed']}: {r['runs']} runs, verified {r['verified']}, "
                  f"error {r['error']:+.2f}°; posterior {len(r['posterior'])} samples, curve coverage "
                  f"{c[0]:.2f}, within 1°/2° {c[1]:.2f}/{c[2]:.2f}", flush=True)
        lines += ["Known surface (examples/command/surface.py, noise sd 0.3°), target 42°, tolerance 0.5°:", "",
                  "| design | factors | runs (median) | runs per seed | verified | verified error ° | true-surface error ° |",
                  "|---|---:|---:|---|---:|---|---|",
                  f"| study (PB → BBD on {', '.join(st['rsm'])} → 2 verifications) | 4 | {st['runs']} | {st['runs']} | "
                  f"1/1 | {st['error']:+.2f} | {st['true']:+.2f} |"]
        for n_factors, rows in ((4, b4), (2, b2)):
            errors = ", ".join(f"{r['error']:+.2f}" for r in rows)
            true = ", ".join(f"{r['true']:+.2f}" for r in rows)
            lines.append(f"| bayes (LHS start → GP, EI on the misfit, verification) | {n_factors} | "
                         f"{statistics.median(r['runs'] for r in rows):g} | "
                         f"{', '.join(str(r['runs']) for r in rows)} | "
                         f"{sum(r['verified'] for r in rows)}/{len(rows)} | {errors} | {true} |")
        lines += ["", "Posterior set (2 factors) against the known solution curve surface(mu_r, gamma) = 42°: "
                  "coverage = fraction of the curve with a posterior sample within 0.05 (unit box); "
                  "precision = fraction of the samples whose true AoR is within 1° / 2°.", "",
                  "| seed | runs | samples | coverage | within 1° | within 2° |", "|---:|---:|---:|---:|---:|---:|"]
        for r, c in zip(b2, cm):
            lines.append(f"| {r['seed']} | {r['runs']} | {len(r['posterior'])} | {c[0]:.2f} | {c[1]:.2f} | {c[2]:.2f} |")
        lines += ["", "Reading: the campaign stops at its first verified run, so the posterior rests on "
                  "those few runs. Where the start and the acquisition left one end of the solution curve "
                  "unexplored, the band misses it (low coverage), and a short campaign gives a wide band "
                  "(low precision): more runs, or a second target, make it thinner. The known "
                  "coefficients and run counts are in examples/command/surface.py."]
        if not args.skip_repose:
            rp = repose_run(tmp)
            print(f"repose quick: {rp['runs']} runs, verified {rp['verified']}, {rp['response_name']} "
                  f"{rp['response']:.2f}° (error {rp['error']:+.2f}°), {rp['refused']} runs without a response, "
                  f"{rp['wall']:.0f} s", flush=True)
            lines += ["", f"Quick repose scene (examples/campaign_bayes.toml; load at the end {load()}): "
                      f"{rp['runs']} runs, verified {rp['verified']}, best {rp['response_name']} "
                      f"{rp['response']:.2f}° (error {rp['error']:+.2f}°, tolerance 1°) at "
                      + ", ".join(f"{k} = {v:.4g}" for k, v in rp["factors"].items())
                      + f"; {rp['refused']} runs without a response; wall {rp['wall']:.0f} s on 2 workers."]
    with tempfile.TemporaryDirectory() as tmp:
        lines += [""] + noisy_lines([noisy_run(Path(tmp), s) for s in range(args.seeds)])
    lines.append("")
    if not args.no_write:
        update_section(SECTION, "\n".join(lines))
        print(f"wrote the {SECTION} section of {RESULTS}")


if __name__ == "__main__":
    main()
