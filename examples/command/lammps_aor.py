"""Worked example: LAMMPS as demcal's simulator through the command scene (docs/calibrate.md).

    python lammps_aor.py PARAMS_JSON OUT_DIR [--lmp lmp] [--np 1]

Reads demcal's ``params.json`` (``parameters``: the factor values by key, ``seed``), writes a
LAMMPS input for an angle-of-repose test (spheres poured through a conical funnel onto a
disc, Hertz-Mindlin + JKR + rolling friction: ``pair_style granular``), runs it, and leaves
``OUT_DIR/dump.heap`` (columns ``id x y z radius``) for demcal to measure with its own
Gaussian-inflection estimator. Keys it reads (SI units; the defaults in ``DEFAULTS``):
``particle_particle.static_friction``, ``particle_particle.rolling_friction``,
``particle_particle.surface_energy``, ``particle_particle.restitution``,
``material.shear_modulus``, ``material.poisson``, ``material.density``.

The campaign file (``[command] disc_diameter`` so spheres that rolled off are not measured):

    scene = "command"
    [command]
    argv = ["{python}", "command/lammps_aor.py", "{params}", "{out}", "--np", "4"]
    parameters = ["particle_particle.static_friction", "particle_particle.rolling_friction",
                  "particle_particle.surface_energy"]
    disc_diameter = 0.04
    pixel_mm = 0.25
    timeout_s = 7200

Needs LAMMPS with the GRANULAR package (``pip install lammps mpich`` gives ``lmp``). Not run
in demcal's CI; the geometry is the quick preset's (docs/repose.md), smaller if you like.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

DEFAULTS = {
    "material.density": 1500.0, "material.shear_modulus": 1.0e6, "material.poisson": 0.3,
    "particle_particle.restitution": 0.5, "particle_particle.static_friction": 0.6,
    "particle_particle.rolling_friction": 0.1, "particle_particle.surface_energy": 0.05,
}
RADIUS = 1.0e-3            # m, mean sphere radius (±10 % uniform)
N_SPHERES = 1000
DISC_R = 0.02              # m
FUNNEL = {"r_top": 0.022, "r_out": 0.010, "z_out": 0.030, "z_top": 0.060}   # m
T_END = 1.5                # s


def lammps_input(p: dict, seed: int) -> str:
    e = 2 * p["material.shear_modulus"] * (1 + p["material.poisson"])     # Young's modulus
    cor = p["particle_particle.restitution"]
    # EDEM/Hertz-Mindlin damping ratio from the restitution (Tsuji): β = ln e / √(ln² e + π²)
    beta = -math.log(cor) / math.sqrt(math.log(cor) ** 2 + math.pi**2)
    model = (f"jkr {e:.6g} {beta:.6g} {p['material.poisson']} {p['particle_particle.surface_energy']:.6g} "
             f"damping tsuji tangential mindlin NULL 1.0 {p['particle_particle.static_friction']:.6g} "
             f"rolling sds {0.25 * e * RADIUS:.6g} 0.3 {p['particle_particle.rolling_friction']:.6g} "
             f"twisting marshall")
    f = FUNNEL
    dt = 0.1 * math.pi * 0.9 * RADIUS * math.sqrt(p["material.density"] / p["material.shear_modulus"]) / (
        0.1631 * p["material.poisson"] + 0.8766)                           # 10 % of the Rayleigh step
    steps = int(T_END / dt)
    return f"""# demcal command scene: AoR test in LAMMPS (examples/command/lammps_aor.py)
units si
atom_style sphere
atom_modify map array
boundary f f fm
newton off
comm_modify vel yes
region box block -0.03 0.03 -0.03 0.03 -0.03 0.07 units box
create_box 1 box
neighbor {0.5 * RADIUS:.6g} bin
neigh_modify delay 0
pair_style granular
pair_coeff * * {model}
region disc cylinder z 0 0 {DISC_R} -0.001 0.0 side in units box
region funnel cone z 0 0 {f['r_out']} {f['r_top']} {f['z_out']} {f['z_top']} open 1 open 2 units box
fix disc all wall/gran/region granular {model} region disc
fix funnel all wall/gran/region granular {model} region funnel
region feed cylinder z 0 0 {0.8 * f['r_top']} {0.8 * f['z_top']} {0.98 * f['z_top']} units box
fix pour all pour {N_SPHERES} 1 {seed} region feed diam range {1.8 * RADIUS} {2.2 * RADIUS} dens {p['material.density']} {p['material.density']}
fix integrate all nve/sphere
fix grav all gravity 9.81 vector 0 0 -1
timestep {dt:.6g}
thermo 10000
run {steps}
write_dump all custom dump.heap id x y z radius modify sort id format float %.12g
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("params")
    ap.add_argument("out")
    ap.add_argument("--lmp", default="lmp")
    ap.add_argument("--np", type=int, default=1)
    a = ap.parse_args()
    spec = json.loads(Path(a.params).read_text())
    p = {**DEFAULTS, **{k: float(v) for k, v in spec["parameters"].items() if k in DEFAULTS}}
    out = Path(a.out)
    (out / "in.aor").write_text(lammps_input(p, int(spec["seed"]) % 900_000_000 + 1))
    lmp = shutil.which(a.lmp)
    if lmp is None:
        print(f"lammps_aor.py: no {a.lmp} on PATH (pip install lammps mpich)", file=sys.stderr)
        return 2
    cmd = [lmp, "-in", "in.aor", "-log", "log.lammps"]
    if a.np > 1:
        cmd = [shutil.which("mpirun") or "mpirun", "-np", str(a.np), *cmd]
    # stderr goes to demcal (its tail is the failed run's reason); a non-zero exit fails the run
    return subprocess.run(cmd, cwd=out, stdout=subprocess.DEVNULL).returncode


if __name__ == "__main__":
    sys.exit(main())
