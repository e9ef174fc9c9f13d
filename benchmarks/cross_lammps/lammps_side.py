"""The LAMMPS half of heap for heap: input generated from :mod:`pour`, run by the lammps module.

LAMMPS (PyPI wheel, ``pip install lammps mpich``) runs serially in this process; the
wheel's MPI library lives in the venv's ``lib/``, which must be on ``LD_LIBRARY_PATH``
before the process starts (:func:`ensure_library_path` re-executes the script with it).
The input's header and the library path are shared with ``bench_engine.py``
(``benchmarks/lammps_setup.py``).
"""

from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from pour import PourSpec, box, coefficients, initial_state

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # benchmarks/lammps_setup.py
from lammps_setup import ensure_library_path, granular_header  # noqa: E402, F401 (re-exported)


def model_args(spec: PourSpec, gamma: float, wall: bool) -> str:
    """``jkr … damping viscoelastic tangential mindlin NULL 1.0 μ rolling sds …`` (pair or wall)."""
    c = coefficients(spec, gamma)
    e = c.wall_youngs_modulus if wall else c.youngs_modulus
    g = c.wall_surface_energy if wall else c.surface_energy
    return (f"jkr {e:.17g} {c.eta_n0:.17g} {c.poisson:.17g} {g:.17g} damping viscoelastic "
            f"tangential mindlin NULL 1.0 {c.static_friction:.17g} "
            f"rolling sds {c.rolling_stiffness:.17g} {c.rolling_damping:.17g} "
            f"{c.rolling_friction:.17g}")


def input_script(spec: PourSpec, gamma: float, lo, hi, thermo_every: int) -> str:
    head = granular_header(f"demcal benchmarks/cross_lammps: heap for heap, γ = {gamma} J/m²",
                           "pour.data", 0.6e-3, model_args(spec, gamma, wall=False))
    return head + f"""region disc cylinder z 0 0 {spec.disc_diameter / 2:.17g} {-spec.disc_thickness:.17g} 0 side out units box
fix disc all wall/gran/region granular {model_args(spec, gamma, wall=True)} region disc
fix integrate all nve/sphere
fix grav all gravity 9.81 vector 0 0 -1
thermo_style custom step atoms ke
thermo_modify lost ignore norm no flush yes
timestep {spec.dt:.17g}
thermo {thermo_every}
run {spec.steps}
write_dump all custom final.dump id radius x y z vx vy vz modify sort id format float %.17g
"""


def data_file(spec: PourSpec, x: np.ndarray, r: np.ndarray, lo, hi) -> str:
    head = ["demcal cross_lammps pour", "", f"{len(r)} atoms", "1 atom types", ""]
    for k, ax in enumerate("xyz"):
        head.append(f"{lo[k]:.17g} {hi[k]:.17g} {ax}lo {ax}hi")
    head += ["", "Atoms # sphere", ""]
    body = [f"{i + 1} 1 {2 * r[i]:.17g} {spec.density:.17g} {x[i, 0]:.17g} {x[i, 1]:.17g} "
            f"{x[i, 2]:.17g}" for i in range(len(r))]
    return "\n".join(head + body) + "\n"


def run(spec: PourSpec, gamma: float, seed: int, out: Path) -> dict:
    """Run the pour in LAMMPS in ``out``; returns the run record (final state in final.npz)."""
    from lammps import lammps

    out.mkdir(parents=True, exist_ok=True)
    x, r = initial_state(spec, seed)
    lo, hi = box(spec, x)
    every = max(1, int(round(0.01 / spec.dt)))
    (out / "in.pour").write_text(input_script(spec, gamma, lo, hi, every))
    (out / "pour.data").write_text(data_file(spec, x, r, lo, hi))
    here = os.getcwd()
    os.chdir(out)
    try:
        t0 = time.perf_counter()
        lmp = lammps(cmdargs=["-log", "log.lammps", "-screen", "none", "-nocite"])
        lmp.file("in.pour")
        lmp.close()
        wall = time.perf_counter() - t0
    finally:
        os.chdir(here)
    log = (out / "log.lammps").read_text()
    thermo = [(int(a), int(b), float(c)) for a, b, c in
              re.findall(r"^\s*(\d+)\s+(\d+)\s+([0-9.eE+-]+)\s*$", log, re.M)]
    dump = np.loadtxt(out / "final.dump", skiprows=9)
    ids = dump[:, 0].astype(int) - 1
    pos, vel = np.full((spec.n, 3), np.nan), np.full((spec.n, 3), np.nan)
    pos[ids], vel[ids] = dump[:, 2:5], dump[:, 5:8]
    np.savez_compressed(out / "final.npz", position=pos, radius=r, velocity=vel)
    version = re.search(r"LAMMPS \(([^)]*)\)", log)
    natoms = thermo[-1][1] if thermo else len(ids)
    return {
        "engine": "lammps",
        "version": version.group(1) if version else "",
        "gamma": gamma, "seed": seed, "steps": spec.steps, "dt": spec.dt,
        "simulated_time_s": spec.steps * spec.dt, "wall_s": wall,
        "n_final": int(natoms), "n_removed": spec.n - int(natoms),
        "kinetic_energy_end_J": thermo[-1][2] if thermo else None,   # translational (ke)
        "kinetic_energy_history": [(s * spec.dt, ke) for s, _, ke in thermo],
        "load_end": os.getloadavg()[0],
    }
