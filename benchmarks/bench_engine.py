"""Engine speed: particle-steps per second on a dense JKR packing, demcal vs LAMMPS (DESIGN §9).

The packing (``benchmarks/data/packing_50000.npz``, made once by ``make_packing.py``) holds
50,000 spheres of mean radius 1 mm (sd 0.1 mm, truncated at ±3 sd) jammed in a closed
cubic box of six plane walls, at a mean overlap of ~0.2 % of the radius: about six
contacts per sphere, and close to the JKR zero-load overlap of the material below, so the
packing stays dense and contact-rich while it runs.

Both engines run the same packing, time step and model as closely as LAMMPS allows:

* demcal: Hertz-Mindlin + JKR (EDEM V1), restitution damping, type A and type C rolling
  friction, 2 numba threads.
* LAMMPS (PyPI wheel, 2 MPI ranks): ``pair_style granular`` with ``jkr``, ``damping
  viscoelastic`` (LAMMPS allows no restitution-based damping with jkr; η_n0 is chosen so
  that η_n = η_n0·a·m* equals demcal's damping at the zero-load contact of two mean
  spheres), ``tangential mindlin NULL`` (k_t = 8G*, as demcal) with the tangential damping
  ratio of demcal, ``rolling sds`` with k_roll from demcal's type-C spring
  (2.25 k_n μ_r² R*², k_n = 2E*a₀, divided by R*² since sds acts as a pseudo-force), and
  ``fix wall/gran granular`` walls with the same coefficients.
  Known model differences: LAMMPS's JKR is hysteretic (no force before first touch), its
  Coulomb and rolling limits use |F_ne + 2F_pulloff| instead of the repulsive part.

Contacts per particle are counted the same way for both engines from the final positions
(pairs with overlap ≥ δ_c, the JKR range, and pairs with overlap > 0), plus LAMMPS's own
``compute contact/atom``.

    python benchmarks/bench_engine.py [--steps 1000] [--repeat 3] [--skip-lammps] [--no-scaling]
    python benchmarks/bench_engine.py --baseline /tmp/base --repeat 3   # speed vs a checkout

LAMMPS: ``pip install lammps mpich`` (``pip install demcal[lammps]``); the venv's ``lib/``
must be on ``LD_LIBRARY_PATH`` (the script sets it for the child process).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

from lammps_setup import granular_header  # benchmarks/lammps_setup.py
from results import RESULTS, update_section  # benchmarks/results.py

import numba
import numpy as np
from scipy.spatial import cKDTree

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

from demcal.dem.materials import InteractionPair, Material, damping_beta  # noqa: E402
from demcal.dem.simulation import PHASES, ParticleSet, Simulation  # noqa: E402
from demcal.dem.walls import PlaneWall  # noqa: E402

PACKING = HERE / "data" / "packing_50000.npz"
SECTION = "bench_engine.py"

# The material of particles and walls (a soil-like substrate, DESIGN §4 ranges).
DENSITY = 1500.0          # kg/m³
SHEAR_MODULUS = 1.0e7     # Pa
POISSON = 0.3
RESTITUTION = 0.5
STATIC_FRICTION = 0.5
ROLLING_FRICTION = 0.1
SURFACE_ENERGY = 0.5      # J/m²
RAYLEIGH_FRACTION = 0.1


def effective_moduli():
    e = 2 * SHEAR_MODULUS * (1 + POISSON)
    e_eff = 1.0 / (2 * (1 - POISSON**2) / e)
    g_eff = 1.0 / (2 * 2 * (2 - POISSON) * (1 + POISSON) / e)
    return e, e_eff, g_eff


def jkr_cutoff_overlap(r_eff, e_eff, gamma):
    """δ_c = a_c²/R* − √(4πγa_c/E*), a_c = [9πγR*²/(2E*)·(3/4 − 1/√2)]^{1/3} (DESIGN §3)."""
    a_c = (9 * math.pi * gamma * r_eff**2 / (2 * e_eff) * (0.75 - 1 / math.sqrt(2))) ** (1 / 3)
    return a_c**2 / r_eff - np.sqrt(4 * math.pi * gamma * a_c / e_eff)


def count_contacts(x, r):
    """(contacts/particle within the JKR range, contacts/particle with overlap > 0)."""
    alive = np.all(np.isfinite(x), axis=1)
    x, r = x[alive], r[alive]
    _, e_eff, _ = effective_moduli()
    pairs = cKDTree(x).query_pairs(2 * r.max() + 1e-4, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    overlap = r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1)
    r_eff = r[i] * r[j] / (r[i] + r[j])
    in_range = overlap >= jkr_cutoff_overlap(r_eff, e_eff, SURFACE_ENERGY)
    n = len(r)
    return 2 * int(in_range.sum()) / n, 2 * int((overlap > 0).sum()) / n


def load_packing(path):
    with np.load(path) as d:
        return d["position"].copy(), d["radius"].copy(), d["box"].copy()


def box_walls(box, material):
    lo, hi = np.zeros(3), np.asarray(box, float)
    walls = []
    for k in range(3):
        n = np.zeros(3)
        n[k] = 1.0
        walls.append(PlaneWall(lo, n, material))
        walls.append(PlaneWall(hi, -n, material))
    return walls


# --------------------------------------------------------------------------- demcal


def run_demcal(x, r, box, steps, warmup, rolling_model, threads):
    bulk = Material("bulk", DENSITY, SHEAR_MODULUS, POISSON)
    pair = InteractionPair(("bulk", "bulk"), RESTITUTION, STATIC_FRICTION, ROLLING_FRICTION,
                           SURFACE_ENERGY)
    t_build = time.perf_counter()
    sim = Simulation([bulk], [pair], ParticleSet(x, r, "bulk"), box_walls(box, "bulk"),
                     dt_rayleigh_fraction=RAYLEIGH_FRACTION, rolling_model=rolling_model)
    t_build = time.perf_counter() - t_build
    sim.run(sim.time + warmup * sim.dt, threads=threads)  # compile + first rebuilds
    res = sim.run(sim.time + steps * sim.dt, threads=threads)
    z_range, z_over = count_contacts(sim.positions, sim.radii)
    return {
        "engine": f"demcal (rolling type {rolling_model}, {threads} thread{'s' if threads > 1 else ''})",
        "steps": res.steps,
        "wall_s": res.wall_time_s,
        "pps": len(r) * res.steps / res.wall_time_s,
        "contacts_range": z_range,
        "contacts_overlap": z_over,
        "dt": sim.dt,
        "n_removed": res.n_removed,
        "kinetic_energy": sim.kinetic_energy(),
        "setup_s": t_build,
        "profile": dict(res.timings_s),
        "note": f"{sim.n_pairs} candidate pairs, {sim.n_rebuilds} neighbour rebuilds",
    }


# --------------------------------------------------------------------------- LAMMPS


def lammps_commands():
    """(mpirun, lmp) from the running venv, or None with the reason."""
    bindir = Path(sys.executable).parent
    mpirun = next((bindir / n for n in ("mpirun", "mpiexec") if (bindir / n).exists()), None)
    lmp = bindir / "lmp"
    if mpirun is None:
        return None, f"no mpirun/mpiexec in {bindir} (pip install mpich)"
    if not lmp.exists():
        return None, f"no lmp in {bindir} (pip install lammps)"
    return (str(mpirun), str(lmp)), ""


def lammps_input(n, box, dt, steps, warmup, skin):
    e, e_eff, g_eff = effective_moduli()
    r_mean, m_mean = 1e-3, DENSITY * 4 / 3 * math.pi * 1e-9
    r_eff, m_eff = r_mean / 2, m_mean / 2
    # JKR zero-load contact radius of two mean spheres: a0 = (9πγR*²/E*)^{1/3}.
    a0 = (9 * math.pi * SURFACE_ENERGY * r_eff**2 / e_eff) ** (1 / 3)
    beta = abs(damping_beta(RESTITUTION))
    c_edem = 2 * math.sqrt(5 / 6) * beta * math.sqrt(2 * e_eff * a0 * m_eff)  # N s/m at a0
    eta_n0 = c_edem / (a0 * m_eff)                   # viscoelastic: η_n = η_n0 a m*
    x_gamma_t = math.sqrt(8 * g_eff / (2 * e_eff))   # demcal: √(S_t/S_n) of the normal damping
    k_n = 2 * e_eff * a0
    k_roll = 2.25 * k_n * ROLLING_FRICTION**2        # type-C k_r / R*² (pseudo-force form)
    i_eff = 0.4 * m_mean * r_mean**2 / 2
    gamma_roll = 2 * 0.3 * math.sqrt(k_roll * r_eff**2 * i_eff) / r_eff**2  # η_r = 0.3
    model = (f"jkr {e:.6g} {eta_n0:.6g} {POISSON} {SURFACE_ENERGY} damping viscoelastic "
             f"tangential mindlin NULL {x_gamma_t:.6g} {STATIC_FRICTION} "
             f"rolling sds {k_roll:.6g} {gamma_roll:.6g} {ROLLING_FRICTION}")
    L = box
    pad = 0.05 * max(L)
    head = granular_header(f"demcal bench_engine.py: dense JKR packing of {n} spheres",
                           "packing.data", skin, model)
    return head + f"""fix wx all wall/gran granular {model} xplane 0.0 {L[0]:.9g}
fix wy all wall/gran granular {model} yplane 0.0 {L[1]:.9g}
fix wz all wall/gran granular {model} zplane 0.0 {L[2]:.9g}
fix integrate all nve/sphere
fix grav all gravity 9.81 vector 0 0 -1
compute cpa all contact/atom
compute csum all reduce sum c_cpa
thermo_style custom step atoms ke c_csum
thermo_modify norm no
timestep {dt:.9g}
thermo {max(warmup, 1)}
run {warmup}
thermo {steps}
run {steps}
write_dump all custom final.dump id radius x y z modify sort id format float %.17g
""", pad


def lammps_data(x, r, box, pad):
    lines = ["demcal bench_engine packing", "", f"{len(r)} atoms", "1 atom types", ""]
    for k, ax in enumerate("xyz"):
        lines.append(f"{-pad:.9g} {box[k] + pad:.9g} {ax}lo {ax}hi")
    lines += ["", "Atoms # sphere", ""]
    body = "\n".join(
        f"{i + 1} 1 {2 * r[i]:.17g} {DENSITY:.17g} {x[i, 0]:.17g} {x[i, 1]:.17g} {x[i, 2]:.17g}"
        for i in range(len(r))
    )
    return "\n".join(lines) + "\n" + body + "\n"


def run_lammps(x, r, box, dt, steps, warmup, ranks, skin):
    cmds, why = lammps_commands()
    if cmds is None:
        return None, why
    mpirun, lmp = cmds
    work = Path(tempfile.mkdtemp(prefix="demcal_bench_lammps_"))
    try:
        text, pad = lammps_input(len(r), box, dt, steps, warmup, skin)
        (work / "in.bench").write_text(text)
        (work / "packing.data").write_text(lammps_data(x, r, box, pad))
        env = dict(os.environ)
        venv_lib = str(Path(sys.executable).parent.parent / "lib")
        env["LD_LIBRARY_PATH"] = venv_lib + os.pathsep + env.get("LD_LIBRARY_PATH", "")
        env["OMP_NUM_THREADS"] = "1"
        proc = subprocess.run(
            [mpirun, "-np", str(ranks), lmp, "-in", "in.bench", "-log", "log.lammps",
             "-screen", "none"],
            cwd=work, env=env, capture_output=True, text=True, timeout=3600,
        )
        log = (work / "log.lammps").read_text() if (work / "log.lammps").exists() else ""
        if proc.returncode != 0 or "ERROR" in log:
            err = next((ln for ln in (log + proc.stderr + proc.stdout).splitlines()
                        if "ERROR" in ln), (proc.stderr or proc.stdout).strip()[-300:])
            return None, f"LAMMPS failed: {err}"
        loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", log)
        if len(loops) < 2:
            return None, "LAMMPS log has no timing of the measured run"
        wall, procs, nsteps = float(loops[-1][0]), int(loops[-1][1]), int(loops[-1][2])
        thermo = re.findall(r"^\s*(\d+)\s+(\d+)\s+([0-9.eE+-]+)\s+([0-9.eE+-]+)\s*$", log, re.M)
        natoms, ke, csum = int(thermo[-1][1]), float(thermo[-1][2]), float(thermo[-1][3])
        dump = np.loadtxt(work / "final.dump", skiprows=9)
        z_range, z_over = count_contacts(dump[:, 2:5], dump[:, 1])
        return {
            "engine": f"LAMMPS {lammps_version(log)} ({procs} MPI ranks)",
            "steps": nsteps,
            "wall_s": wall,
            "pps": natoms * nsteps / wall,
            "contacts_range": z_range,
            "contacts_overlap": z_over,
            "dt": dt,
            "n_removed": len(r) - natoms,
            "kinetic_energy": ke,
            "setup_s": float("nan"),
            "note": f"compute contact/atom: {csum / natoms:.2f} per particle",
        }, ""
    except subprocess.TimeoutExpired:
        return None, "LAMMPS run timed out"
    finally:
        shutil.rmtree(work, ignore_errors=True)


def lammps_version(log):
    m = re.search(r"LAMMPS \(([^)]*)\)", log)
    return m.group(1) if m else ""


# --------------------------------------------------------------------------- report


def table(rows):
    head = ("| engine | steps | wall time (s) | particle-steps/s (median) | range | "
            "contacts/particle (JKR range) | contacts/particle (overlap > 0) | notes |\n"
            "|---|---:|---:|---:|---|---:|---:|---|")
    body = [
        f"| {r['engine']} | {r['steps']} | {r['wall_s']:.2f} | {r['pps']:.3g} | "
        f"{r.get('pps_min', r['pps']):.3g}-{r.get('pps_max', r['pps']):.3g} | "
        f"{r['contacts_range']:.2f} | {r['contacts_overlap']:.2f} | {r['note']} |"
        for r in rows
    ]
    return "\n".join([head, *body])


def compare_with_baseline(baseline: Path, repeat: int, steps: int, threads: int,
                          write: bool) -> None:
    """demcal of this checkout against another checkout's (e.g. ``git worktree add
    /tmp/base main``), default law (rolling type A), alternating runs; medians.

    Each run is a fresh ``bench_engine.py --skip-lammps --rolling A --no-write`` process
    of its own checkout (each imports its own ``src/``), so both pay the same start-up and
    the alternation spreads the machine's load over both.
    """
    scripts = {"baseline": baseline / "benchmarks" / "bench_engine.py",
               "this checkout": HERE / "bench_engine.py"}
    for name, path in scripts.items():
        if not path.is_file():
            sys.exit(f"error: {path}: no bench_engine.py in the {name}")
    pps: dict[str, list[float]] = {k: [] for k in scripts}
    loads = []
    # one run of the default law per process: this checkout's script also has to skip its
    # repetitions and its thread scaling (an older one knows neither option)
    extra = {"baseline": [], "this checkout": ["--repeat", "1", "--no-scaling"]}
    for rep in range(repeat):
        for name, path in scripts.items():
            proc = subprocess.run(
                [sys.executable, str(path), "--skip-lammps", "--rolling", "A", "--no-write",
                 "--steps", str(steps), "--threads", str(threads), *extra[name]],
                capture_output=True, text=True, timeout=3600)
            m = re.search(r"demcal \(rolling type A[^)]*\): ([0-9.eE+]+) particle-steps/s",
                          proc.stdout)
            if proc.returncode != 0 or m is None:
                sys.exit(f"error: {name} run failed: {(proc.stderr or proc.stdout)[-400:]}")
            pps[name].append(float(m.group(1)))
            loads.append(os.getloadavg()[0])
            print(f"run {rep + 1} {name}: {pps[name][-1]:.4g} particle-steps/s "
                  f"(load {loads[-1]:.1f})", flush=True)
    med = {k: float(np.median(v)) for k, v in pps.items()}
    ratio = med["this checkout"] / med["baseline"]
    print(f"median: baseline {med['baseline']:.4g}, this checkout {med['this checkout']:.4g} "
          f"particle-steps/s; ratio {ratio:.3f}")
    if write:
        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        text = "\n".join([
            f"Run {stamp}: `python benchmarks/bench_engine.py --baseline {baseline} --repeat "
            f"{repeat} --steps {steps}`; default law (EDEM JKR V1, rolling type A), "
            f"{threads} numba threads, runs alternating baseline / this checkout; load "
            f"average {min(loads):.1f}-{max(loads):.1f} during the runs "
            + ("(above the core count: a loaded machine, figures are noisy)."
               if max(loads) > (os.cpu_count() or 1) else "."),
            "",
            "| checkout | particle-steps/s (each run) | median |", "|---|---|---:|",
            *[f"| {k} | {', '.join(f'{x:.4g}' for x in v)} | {med[k]:.4g} |"
              for k, v in pps.items()],
            "",
            f"Ratio this checkout / baseline (medians): **{ratio:.3f}**.",
        ])
        update_section("bench_engine.py --baseline", text)
        print(f"wrote the 'bench_engine.py --baseline' section of {RESULTS}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--packing", type=Path, default=PACKING)
    ap.add_argument("--steps", type=int, default=1000, help="measured steps per engine")
    ap.add_argument("--warmup", type=int, default=50, help="steps before timing")
    ap.add_argument("--threads", type=int, default=2, help="numba threads of demcal")
    ap.add_argument("--ranks", type=int, default=2, help="MPI ranks of LAMMPS")
    ap.add_argument("--rolling", choices=["A", "C", "both"], default="both")
    ap.add_argument("--skip-lammps", action="store_true")
    ap.add_argument("--no-scaling", action="store_true",
                    help="skip the thread-scaling runs (1 .. all cores)")
    ap.add_argument("--no-write", action="store_true", help="do not update RESULTS.md")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="another checkout to compare demcal's speed with (default law)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="runs per engine (and per checkout with --baseline)")
    args = ap.parse_args()
    if args.baseline is not None:
        compare_with_baseline(args.baseline.resolve(), args.repeat, args.steps, args.threads,
                              not args.no_write)
        return

    if not args.packing.is_file():
        sys.exit(f"error: {args.packing}: no packing; run benchmarks/make_packing.py first")
    x, r, box = load_packing(args.packing)
    z0 = count_contacts(x, r)
    print(f"packing {args.packing.name}: {len(r)} spheres, box {box * 1e3} mm, "
          f"contacts/particle {z0[0]:.2f} (JKR range), {z0[1]:.2f} (overlap)")
    load_before = os.getloadavg()
    models = ["A", "C"] if args.rolling == "both" else [args.rolling]
    runs: dict[str, list[dict]] = {}
    why = "skipped (--skip-lammps)"

    def demcal_run(model, threads):
        row = run_demcal(x, r, box, args.steps, args.warmup, model, threads)
        runs.setdefault(row["engine"], []).append(row)
        print(f"{row['engine']}: {row['pps']:.3g} particle-steps/s ({row['steps']} steps in "
              f"{row['wall_s']:.2f} s, dt {row['dt']:.3g} s), contacts/particle "
              f"{row['contacts_range']:.2f} (JKR range) / {row['contacts_overlap']:.2f} "
              f"(overlap), removed {row['n_removed']} (load {os.getloadavg()[0]:.1f})",
              flush=True)
        return row

    # demcal and LAMMPS alternate, so that a change of the machine's load hits both
    for rep in range(args.repeat):
        for model in models:
            dt = demcal_run(model, args.threads)["dt"]
        if not args.skip_lammps:
            print(f"LAMMPS: {args.ranks} MPI ranks ...", flush=True)
            row, why = run_lammps(x, r, box, dt, args.steps, args.warmup, args.ranks,
                                  skin=0.25 * float(r.min()))
            if row is not None:
                runs.setdefault(row["engine"], []).append(row)
                print(f"{row['engine']}: {row['pps']:.3g} particle-steps/s "
                      f"({row['steps']} steps in {row['wall_s']:.2f} s), contacts/particle "
                      f"{row['contacts_range']:.2f} (JKR range) / "
                      f"{row['contacts_overlap']:.2f} (overlap); {row['note']} "
                      f"(load {os.getloadavg()[0]:.1f})", flush=True)
            else:
                print(f"LAMMPS: not run: {why}")
    # demcal's thread scaling, default law (rolling type A)
    scaling = {}
    for threads in ([] if args.no_scaling else range(1, (os.cpu_count() or 1) + 1)):
        if threads != args.threads or "A" not in models:
            for _ in range(args.repeat):
                demcal_run("A", threads)
        key = next(k for k in runs if k.startswith(f"demcal (rolling type A, {threads} thread"))
        scaling[threads] = float(np.median([rr["pps"] for rr in runs[key]]))
    load_after = os.getloadavg()

    def summary(name):
        rows = runs[name]
        pps = [rr["pps"] for rr in rows]
        med = rows[int(np.argsort(pps)[len(pps) // 2])]
        return {**med, "pps": float(np.median(pps)), "pps_min": min(pps), "pps_max": max(pps),
                "n": len(pps)}

    main_rows = [summary(k) for k in runs
                 if k.startswith("demcal") and f", {args.threads} thread" in k]
    lammps_rows = [summary(k) for k in runs if k.startswith("LAMMPS")]
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    cpu = platform.processor() or platform.machine()
    ncpu = os.cpu_count() or 1
    quiet = max(load_before[0], load_after[0]) <= ncpu
    lines = [
        f"Run {stamp} on {ncpu} CPU cores ({cpu}), Python {platform.python_version()}, numba "
        f"{numba.__version__}; `python benchmarks/bench_engine.py --steps {args.steps} "
        f"--repeat {args.repeat}`; load average (1 min) {load_before[0]:.1f} before, "
        f"{load_after[0]:.1f} after"
        + ("." if quiet else " (above the core count: other work shared the cores; "
                             "provisional figures)."),
        f"Packing: {len(r)} spheres (mean radius {r.mean() * 1e3:.3f} mm, sd "
        f"{r.std() * 1e3:.3f} mm) in a closed {box[0] * 1e3:.1f} mm box of 6 plane walls; "
        f"JKR γ = {SURFACE_ENERGY} J/m², G = {SHEAR_MODULUS:g} Pa, ν = {POISSON}, "
        f"ρ = {DENSITY:g} kg/m³, e = {RESTITUTION}, μ_s = {STATIC_FRICTION}, "
        f"μ_r = {ROLLING_FRICTION}, gravity on, dt = {dt:.3g} s "
        f"({RAYLEIGH_FRACTION:.0%} of the Rayleigh step). Each engine ran {args.repeat} "
        f"times, alternating; particle-steps/s is the median, with the range.",
        "",
        table(main_rows + lammps_rows),
        "",
    ]
    if lammps_rows:
        lam = lammps_rows[0]
        lines += [f"Ratio {row['engine']} / LAMMPS (medians): **{row['pps'] / lam['pps']:.2f}x**"
                  for row in main_rows]
    else:
        lines.append(f"LAMMPS not run: {why}.")
    if scaling:
        lines += ["", "demcal's thread scaling (rolling type A, median particle-steps/s): "
                  + ", ".join(f"{t} thread{'s' if t > 1 else ''} {v:.3g}"
                              + (f" ({v / scaling[1]:.2f}x)" if t > 1 else "")
                              for t, v in scaling.items()) + "."]
    lines += ["", "Where demcal's time goes (median run, ms per step; `Simulation.timings`):",
              "", "| engine | " + " | ".join(PROFILE_PHASES) + " |",
              "|---|" + "---:|" * len(PROFILE_PHASES)]
    for row in main_rows:
        prof = row["profile"]
        lines.append(f"| {row['engine']} | "
                     + " | ".join(f"{prof.get(k, 0.0) / row['steps'] * 1e3:.3f}"
                                  for k in PROFILE_PHASES) + " |")
    lines += ["", "Model differences that remain (LAMMPS cannot express EDEM's law exactly): "
              "JKR in LAMMPS is hysteretic and limits friction by |F_ne + 2F_pulloff|; "
              "damping is `viscoelastic` (∝ a m*) fitted to demcal's (∝ √(a m*)) at the "
              "zero-load contact; rolling is `sds` (a spring-dashpot-slider like type C)."]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        update_section(SECTION, text)
        print(f"wrote the {SECTION!r} section of {RESULTS}")


#: The phases of the profile table (``Simulation.timings`` plus "other").
PROFILE_PHASES = (*PHASES, "other")


if __name__ == "__main__":
    main()
