"""Worked example: LAMMPS as demcal's simulator through the command scene (docs/calibrate.md).

    python lammps_aor.py PARAMS_JSON OUT_DIR [--lmp lmp] [--np 1] [--count 1000] [--t-end 1.5]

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

Needs LAMMPS with the GRANULAR package (``pip install lammps mpich`` gives ``lmp``; without
``--lmp`` the script takes ``lmp`` from the PATH, else from beside the running Python). The
geometry is close to the quick preset's (docs/repose.md); ``--count`` and ``--t-end`` make it
smaller: ``tests/test_repose_lammps_example.py`` runs it through the command scene with 600
spheres for 1 s (about 50 s of one core) and checks that demcal measures a heap and an angle.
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
V_REF = 0.5                # m/s, the impact speed the damping is matched at


def viscoelastic_eta(p: dict, v_ref: float = V_REF) -> float:
    """η_n0 (1/(m·s)) of LAMMPS's ``damping viscoelastic`` (F_d = η_n0 a m* v_n) that equals
    EDEM's restitution damping 2√(5/6) β √(2E* a m*) (β = ln e / √(ln² e + π²)) at the
    contact radius of two mean spheres meeting head-on at ``v_ref`` (Hertz, a = √(R* δ_max)).

    LAMMPS refuses ``damping tsuji`` (its restitution-based damping) with the cohesive
    ``jkr`` normal model; the viscoelastic damping grows with a, so the restitution it gives
    varies with the impact speed around the asked one.
    """
    g, nu, rho = p["material.shear_modulus"], p["material.poisson"], p["material.density"]
    e_star = 2 * g * (1 + nu) / (2 * (1 - nu**2))          # two equal spheres
    r_star = RADIUS / 2
    m_star = rho * 4 / 3 * math.pi * RADIUS**3 / 2
    d_max = (15 * m_star * v_ref**2 / (16 * e_star * math.sqrt(r_star))) ** 0.4
    a = math.sqrt(r_star * d_max)
    ln_e = math.log(p["particle_particle.restitution"])
    beta = -ln_e / math.sqrt(ln_e**2 + math.pi**2)
    return 2 * math.sqrt(5 / 6) * beta * math.sqrt(2 * e_star * a * m_star) / (a * m_star)


def lammps_input(p: dict, seed: int, n_spheres: int = N_SPHERES, t_end: float = T_END) -> str:
    e = 2 * p["material.shear_modulus"] * (1 + p["material.poisson"])     # Young's modulus
    eta_n0 = viscoelastic_eta(p)
    model = (f"jkr {e:.6g} {eta_n0:.6g} {p['material.poisson']} {p['particle_particle.surface_energy']:.6g} "
             f"damping viscoelastic tangential mindlin NULL 1.0 {p['particle_particle.static_friction']:.6g} "
             f"rolling sds {0.25 * e * RADIUS:.6g} 0.3 {p['particle_particle.rolling_friction']:.6g} "
             f"twisting marshall")
    f = FUNNEL
    dt = 0.1 * math.pi * 0.9 * RADIUS * math.sqrt(p["material.density"] / p["material.shear_modulus"]) / (
        0.1631 * p["material.poisson"] + 0.8766)                           # 10 % of the Rayleigh step
    steps = int(t_end / dt)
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
region disc cylinder z 0 0 {DISC_R} -0.001 0.0 side out units box
region funnel cone z 0 0 {f['r_out']} {f['r_top']} {f['z_out']} {f['z_top']} open 1 open 2 units box
fix disc all wall/gran/region granular {model} region disc
fix funnel all wall/gran/region granular {model} region funnel
region feed cylinder z 0 0 {0.8 * f['r_top']} {0.8 * f['z_top']} {0.98 * f['z_top']} units box
fix pour all pour {n_spheres} 1 {seed} region feed diam range {1.8 * RADIUS} {2.2 * RADIUS} dens {p['material.density']} {p['material.density']}
fix integrate all nve/sphere
fix grav all gravity 9.81 vector 0 0 -1
timestep {dt:.6g}
thermo_modify lost ignore
thermo 10000
run {steps}
write_dump all custom dump.heap id x y z radius modify sort id format float %.12g
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("params")
    ap.add_argument("out")
    ap.add_argument("--lmp", default=None, help="the LAMMPS executable (default: lmp)")
    ap.add_argument("--np", type=int, default=1)
    ap.add_argument("--count", type=int, default=N_SPHERES, help="spheres poured")
    ap.add_argument("--t-end", type=float, default=T_END, help="simulated time, s")
    a = ap.parse_args()
    spec = json.loads(Path(a.params).read_text())
    p = {**DEFAULTS, **{k: float(v) for k, v in spec["parameters"].items() if k in DEFAULTS}}
    out = Path(a.out)
    (out / "in.aor").write_text(lammps_input(p, int(spec["seed"]) % 900_000_000 + 1,
                                             a.count, a.t_end))
    # the PATH, else the running Python's folder (a venv that was not activated)
    lmp = shutil.which(a.lmp or "lmp") or (
        None if a.lmp else shutil.which("lmp", path=str(Path(sys.executable).parent)))
    if lmp is None:
        print(f"lammps_aor.py: no {a.lmp or 'lmp'} on PATH (pip install lammps mpich)",
              file=sys.stderr)
        return 2
    cmd = [lmp, "-in", "in.aor", "-log", "log.lammps"]
    if a.np > 1:
        mpirun = shutil.which("mpirun") or shutil.which("mpirun", path=str(Path(lmp).parent))
        cmd = [mpirun or "mpirun", "-np", str(a.np), *cmd]
    # stderr goes to demcal (its tail is the failed run's reason); a non-zero exit fails the run
    return subprocess.run(cmd, cwd=out, stdout=subprocess.DEVNULL).returncode


if __name__ == "__main__":
    sys.exit(main())
