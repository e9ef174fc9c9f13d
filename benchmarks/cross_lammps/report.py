"""Heap-for-heap report: every run re-measured, the engines compared per γ, RESULTS.md updated.

For each γ and each engine: the mean and sd over seeds of the line-fit, Gaussian and
height/diameter AoR. The difference of the two engines' means is compared with the
seed-to-seed spread (the pooled sd of one run, and the standard error of the difference,
sd·√(1/n_a + 1/n_b)) and with the 2° target.
"""

from __future__ import annotations

import json
import math
import os
import platform
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from pour import measure
from results import update_section

HERE = Path(__file__).resolve().parent
RUNS = HERE / "runs"
SECTION = "cross_lammps/heap_for_heap.py"
METHODS = (("line_fit_deg", "line fit"), ("gaussian_deg", "Gaussian"),
           ("height_diameter_deg", "height/diameter"))
TARGET_DEG = 2.0


def shape_of(position: np.ndarray, radius: np.ndarray, disc_diameter: float) -> dict:
    """Why the Gaussian method does or does not measure a heap: demcal's ``heap_shape`` on
    the disc (``disc_diameter``, m), the best Gaussian's asymptote y0 over the crest height and the height of
    its inflection points (a fraction of the crest: 61 % for a Gaussian on the disc), and
    where each flank is steepest (mm from the profile's end; the profile smoothed over a
    sphere diameter)."""
    from demcal.scenes.repose import measure_heap

    ok = np.all(np.isfinite(position), axis=1) & (position[:, 2] > -2.0 * radius)
    m = measure_heap(position[ok], radius[ok], pixel_mm=0.5, disc_diameter=disc_diameter)
    p = m.profile
    best = m.fit if m.fit is not None else m.refused_fit
    x, y = p.x_mm, p.y_mm
    k = max(3, int(round(2e3 * float(np.median(radius)) / 0.5)) | 1)
    slope = np.gradient(np.convolve(y, np.ones(k) / k, "same"), x)
    top = int(np.argmax(y))
    left = float(x[int(np.argmax(slope[:top]))] - x[0]) if top > 0 else math.nan
    right = float(x[-1] - x[top + int(np.argmin(slope[top:]))])
    return {"heap_shape": m.heap_shape,
            "y0_over_crest": best.y0 / p.height_mm if best is not None else math.nan,
            "inflection_fraction": (min(v for _, v in best.inflection_mm) / p.height_mm
                                    if best is not None else math.nan),
            "steepest_from_end_mm": (left, right), "edge_mm": tuple(m.edge_mm)}


def load_runs(runs: Path = RUNS) -> list[dict]:
    """Every ``run.json`` under ``runs`` (main runs only: ``lammps_…`` and ``demcal_…``),
    re-measured from ``final.npz`` when it is there."""
    out = []
    for p in sorted(runs.glob("*/run.json")):
        engine = p.parent.name.split("_g")[0]
        if engine not in ("lammps", "demcal"):
            continue
        rec = json.loads(p.read_text())
        npz = p.parent / "final.npz"
        if npz.is_file():
            with np.load(npz) as d:
                rec["measurement"] = measure(d["position"], d["radius"])
                rec["shape"] = shape_of(d["position"], d["radius"], rec["spec"]["disc_diameter"])
        out.append(rec)
    return out


def _stats(values: list[float]) -> tuple[float, float, int]:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan, int(v.size)


def compare(runs: list[dict]) -> list[dict]:
    """One row per (γ, method): each engine's mean/sd/n, the difference and the spread."""
    rows = []
    for gamma in sorted({r["gamma"] for r in runs}):
        by = {e: [r for r in runs if r["gamma"] == gamma and r["engine"] == e]
              for e in ("demcal", "lammps")}
        for key, label in METHODS:
            d = _stats([r["measurement"][key] for r in by["demcal"]])
            m = _stats([r["measurement"][key] for r in by["lammps"]])
            diff = d[0] - m[0]
            sds = [s for s in (d[1], m[1]) if math.isfinite(s)]
            pooled = (math.sqrt(((d[2] - 1) * d[1] ** 2 + (m[2] - 1) * m[1] ** 2)
                                / (d[2] + m[2] - 2)) if len(sds) == 2 else
                      (sds[0] if sds else math.nan))
            se = pooled * math.sqrt(1 / d[2] + 1 / m[2]) if d[2] and m[2] else math.nan
            rows.append({"gamma": gamma, "method": label, "demcal": d, "lammps": m,
                         "difference": diff, "seed_sd": pooled, "se_difference": se,
                         "within_target": bool(abs(diff) <= TARGET_DEG) if math.isfinite(diff)
                         else None})
    return rows


def _fmt(s: tuple[float, float, int]) -> str:
    mean, sd, n = s
    if n == 0:
        return "—"
    return f"{mean:.1f}" + (f" ± {sd:.1f}" if math.isfinite(sd) else "") + f" (n={n})"


def table(rows: list[dict]) -> str:
    head = ("| γ (J/m²) | method | demcal mean ± sd (°) | LAMMPS mean ± sd (°) | "
            "difference (°) | seed sd (°) | SE of the difference (°) | within 2° |\n"
            "|---:|---|---:|---:|---:|---:|---:|---|")
    body = []
    for r in rows:
        diff = f"{r['difference']:+.1f}" if math.isfinite(r["difference"]) else "—"
        sd = f"{r['seed_sd']:.1f}" if math.isfinite(r["seed_sd"]) else "—"
        se = f"{r['se_difference']:.1f}" if math.isfinite(r["se_difference"]) else "—"
        ok = {True: "yes", False: "**no**", None: "—"}[r["within_target"]]
        body.append(f"| {r['gamma']:g} | {r['method']} | {_fmt(r['demcal'])} | "
                    f"{_fmt(r['lammps'])} | {diff} | {sd} | {se} | {ok} |")
    return "\n".join([head, *body])


def ke_mark(r: dict) -> str:
    """† where a demcal run recorded only the total (translational + rotational) energy."""
    return "†" if r["engine"] == "demcal" and "kinetic_energy_total_end_J" not in r else ""


def runs_table(runs: list[dict]) -> str:
    head = ("| engine | γ | seed | line fit (°) | Gaussian (°) | H/D (°) | heap_shape | "
            "fit's y0 / crest | inflection height / crest | steepest, from the ends (mm) | "
            "on the heap | removed | KE at end (J) | wall (s) | load |\n"
            "|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    body = []
    for r in sorted(runs, key=lambda r: (r["gamma"], r["engine"], r["seed"])):
        m = r["measurement"]

        def f(x):
            return f"{x:.1f}" if x is not None and math.isfinite(x) else "—"
        sh = r.get("shape") or {}
        frac = lambda v: f"{v:.2f}" if v is not None and math.isfinite(v) else "—"  # noqa: E731
        steep = " / ".join(f(v) for v in sh.get("steepest_from_end_mm", (math.nan, math.nan)))
        body.append(f"| {r['engine']} | {r['gamma']:g} | {r['seed']} | {f(m['line_fit_deg'])} | "
                    f"{f(m['gaussian_deg'])} | {f(m['height_diameter_deg'])} | "
                    f"{sh.get('heap_shape', '—')} | {frac(sh.get('y0_over_crest'))} | "
                    f"{frac(sh.get('inflection_fraction'))} | {steep} | {m['n_heap']} | "
                    f"{r['n_removed']} | {r['kinetic_energy_end_J']:.2g}{ke_mark(r)} | {r['wall_s']:.0f} | "
                    f"{r['load_end']:.1f} |")
    return "\n".join([head, *body])


def variants_table(runs: Path = RUNS / "explore") -> str:
    """The pours tried while choosing the geometry (``runs/explore/``), by what differed."""
    from dataclasses import asdict

    from pour import PourSpec

    now = asdict(PourSpec())
    head = ("| run | differs from the final pour | line fit (°) | H/D (°) | on the heap |\n"
            "|---|---|---:|---:|---:|")
    body = []
    for p in sorted(runs.glob("*/run.json")):
        rec = json.loads(p.read_text())
        m = rec["measurement"]
        diff = ", ".join(f"{k} = {v:g}" for k, v in rec["spec"].items()
                         if k in now and v != now[k] and isinstance(v, (int, float)))
        missing = [k for k in now if k not in rec["spec"]]
        if missing:
            diff += " (no disc: an infinite plate)" if "disc_diameter" in missing else ""
        body.append(f"| {p.parent.name} | {diff or '—'} | {m['line_fit_deg']:.1f} | "
                    f"{m['height_diameter_deg']:.1f} | {m['n_heap']} |")
    return "\n".join([head, *body]) if body else ""


def main(write: bool = True) -> None:
    runs = load_runs()
    if not runs:
        raise SystemExit(f"error: no runs in {RUNS}")
    rows = compare(runs)
    spec = runs[0]["spec"]
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    text = "\n".join([
        f"Report {stamp}, {platform.machine()}, {os.cpu_count()} CPU cores; "
        "`python benchmarks/cross_lammps/heap_for_heap.py report`. The same pour in both "
        f"engines with LAMMPS's law (`lammps_jkr`): {spec['n']} spheres of "
        f"{spec['radius_mean'] * 1e3:g} ± {spec['radius_sd'] * 1e3:g} mm, ρ = {spec['density']:g}, "
        f"G = {spec['shear_modulus']:g} Pa, falling from a column of {spec['column_radius'] * 1e3:g} mm "
        f"radius onto a {spec['disc_diameter'] * 1e3:g} mm steel disc; μ_s = {spec['static_friction']}, "
        f"μ_roll = {spec['rolling_friction']}, e = {spec['restitution_target']} at 1 m/s (η_n0), "
        f"particle-steel γ = {spec['wall_surface_energy']}; dt = {spec['dt_rayleigh_fraction']:.0%} "
        f"of the Rayleigh step, {spec['t_end']} s simulated. Both measured by demcal's estimator "
        "(heap_profile, 4 azimuths, 0.5 mm pixels). Wall times are on the shared, loaded machine "
        "(load in the last column), one core per run: not speed figures.",
        "",
        table(rows),
        "",
        "Runs:",
        "",
        runs_table(runs),
        "",
        "KE at end: translational kinetic energy of all spheres left (LAMMPS `ke`); † demcal "
        "runs made before velocities were saved record translational + rotational energy. "
        "Where both are known, demcal's rotational part is ~99 % of its total (1.0e-7 J of "
        "which 1.3e-9 J translational, γ = 0.1 seed 4): spheres spinning about their contact "
        "normal, which neither law resists (no twisting model in either); LAMMPS's `ke` "
        "does not see rotation.",
    ])
    variants = variants_table()
    if variants:
        text += ("\n\nPours tried while choosing the geometry (LAMMPS, γ as in the name, seed 1): "
                 "first an infinite steel plate under a 5.5 mm column falling from up to 375 mm "
                 "(γ = 0.1: a pancake 130 mm wide and 7 mm high, line fit 14.3°, H/D 6.6°, 2174 "
                 "spheres; its files were overwritten), then the 50 mm disc with narrower or "
                 "faster streams, which sent most spheres off the disc; the final pour is the "
                 "wide, low column with μ_roll = 0.3.\n\n" + variants)
    print(text)
    if write:
        update_section(SECTION, text)
        (HERE / "comparison.json").write_text(json.dumps(rows, indent=1) + "\n")
        print(f"\nwrote the {SECTION!r} section of RESULTS.md and comparison.json")
