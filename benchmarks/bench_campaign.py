"""Throughput of the calibration runner: the demo campaign's screening stage (12 DEM runs of
a 300-sphere heap) with 1 and 2 local worker processes, and the cost of a resume that finds
every run in the store. Writes the ``bench_campaign.py`` section of benchmarks/RESULTS.md.

    PYTHONPATH=src python benchmarks/bench_campaign.py [--workers 1,2] [--no-write]
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import tempfile
import time
from pathlib import Path

from results import RESULTS, update_section  # benchmarks/results.py

from demcal.calibrate.campaign import run_campaign

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "examples" / "campaign_demo.toml"
SECTION = "bench_campaign.py"


def campaign_file(folder: Path, workers: int) -> Path:
    text = DEMO.read_text()
    text = re.sub(r"^stages = .*$", 'stages = ["screening"]', text, flags=re.M)
    text = text.replace('name = "demo"', f'name = "demo"\nworkers = {workers}')
    p = folder / f"screening_w{workers}.toml"
    p.write_text(text)
    return p


def write_section(rows: list[dict], resume_s: float) -> None:
    lines = [f"## {SECTION}", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} CPUs visible; "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. The demo campaign's screening "
             "stage (12 DEM runs, 300 spheres each, one numba thread per run); wall time includes "
             "starting the worker processes (spawn + numba cache load).", "",
             "| workers | runs | wall s | runs/min | mean run s | speed-up |", "|---:|---:|---:|---:|---:|---:|"]
    base = rows[0]["wall"]
    for r in rows:
        lines.append(f"| {r['workers']} | {r['runs']} | {r['wall']:.1f} | {60 * r['runs'] / r['wall']:.1f} | "
                     f"{r['mean_run']:.2f} | {base / r['wall']:.2f} |")
    lines += ["", f"- resume with all 12 runs in the store (nothing to run): {resume_s:.2f} s "
              "(config checks, store look-ups, screening analysis)", ""]
    update_section(SECTION, "\n".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--no-write", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    rows = []
    resume_s = float("nan")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for w in [int(x) for x in args.workers.split(",")]:
            path = campaign_file(tmp, w)
            t0 = time.perf_counter()
            res = run_campaign(path, tmp / f"out_w{w}", progress=False, write_report=False)
            wall = time.perf_counter() - t0
            times = [t for t in res.screening.table["wall_time_s"] if t == t]
            rows.append({"workers": w, "runs": res.runs["ran"], "wall": wall,
                         "mean_run": sum(times) / len(times)})
            print(f"workers {w}: {res.runs['ran']} runs in {wall:.1f} s "
                  f"({60 * res.runs['ran'] / wall:.1f} runs/min, mean run {rows[-1]['mean_run']:.2f} s)", flush=True)
            t0 = time.perf_counter()
            again = run_campaign(path, tmp / f"out_w{w}", progress=False, write_report=False)
            resume_s = time.perf_counter() - t0
            assert again.runs["ran"] == 0
            print(f"  resume with everything stored: {resume_s:.2f} s", flush=True)
    if not args.no_write:
        write_section(rows, resume_s)
        print(f"wrote the {SECTION} section of {RESULTS}")


if __name__ == "__main__":
    main()
