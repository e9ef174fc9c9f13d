"""Force for force: demcal's ``lammps_jkr`` against LAMMPS's ``pair_style granular``.

Two spheres (radii 1.0 and 0.9 mm), and a sphere and a plane, are driven through the same
prescribed path in both engines: an approach from a gap to an overlap, a shear with both
spheres spinning, and a retraction past the JKR pull-off. Neither engine integrates: each
step the positions, velocities and spins are set from the path and one force evaluation
runs (with the contact history advanced, as in a real step). Per step the normal force,
the tangential force and the rolling torque on sphere i are compared.

demcal: ``contact = "lammps_jkr"`` (``jkr_lammps``, ``viscoelastic``, ``marshall``,
``mindlin_lammps``, ``sds``). LAMMPS: ``pair_style granular`` / ``fix wall/gran granular``
with ``jkr E η_n0 ν γ damping viscoelastic tangential mindlin NULL 1.0 μ_s rolling sds
k_roll γ_roll μ_roll``. Criterion (DESIGN issue 10): every step within 1e-6 relative, with
an absolute floor of 1e-12 N (forces) and 1e-12 N × R_i (torques).

    python benchmarks/cross_lammps/force_for_force.py [--json] [--no-write]

Needs the optional extra (``pip install -e ".[lammps]"``); the script sets
``LD_LIBRARY_PATH`` to the venv's ``lib/`` (LAMMPS's MPI library) and re-executes itself.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))                 # benchmarks/results.py
sys.path.insert(0, str(HERE.parent.parent / "src"))

SECTION = "cross_lammps/force_for_force.py"
REL_TOL = 1e-6
FORCE_FLOOR = 1e-12        # N


@dataclass(frozen=True)
class Law:
    """The contact law's coefficients (SI), the same in both engines."""

    density: float = 1200.0
    shear_modulus: float = 1.0e7
    poisson: float = 0.3
    surface_energy: float = 0.1
    eta_n0: float = 2.0e8
    static_friction: float = 0.5
    rolling_stiffness: float = 1.0e3
    rolling_damping_coefficient: float = 2.0e-3
    rolling_friction: float = 0.1

    @property
    def youngs_modulus(self) -> float:
        return 2.0 * self.shear_modulus * (1.0 + self.poisson)

    def lammps_model(self) -> str:
        return (f"jkr {self.youngs_modulus!r} {self.eta_n0!r} {self.poisson!r} "
                f"{self.surface_energy!r} damping viscoelastic tangential mindlin NULL 1.0 "
                f"{self.static_friction!r} rolling sds {self.rolling_stiffness!r} "
                f"{self.rolling_damping_coefficient!r} {self.rolling_friction!r}")


@dataclass(frozen=True)
class Path_:
    """A prescribed path: per step the state of sphere i and of sphere j (or the plane)."""

    kind: str                 # "sphere-sphere" or "sphere-plane"
    r_i: float
    r_j: float                # 0 for the plane
    dt: float
    x_i: np.ndarray           # (S, 3) m
    v_i: np.ndarray
    w_i: np.ndarray           # rad/s
    x_j: np.ndarray
    v_j: np.ndarray
    w_j: np.ndarray

    @property
    def steps(self) -> int:
        return len(self.x_i)


def make_path(kind: str, dt: float = 1e-6, speed: float = 0.01, spin: float = 60.0,
              n_approach: int = 160, n_shear: int = 240, n_retract: int = 200) -> Path_:
    """Approach along the normal, shear with spin, retract past pull-off (constant speeds).

    Sphere-sphere: i stays at the origin, j comes down onto it from a 0.2 µm gap. Sphere-
    plane: the plane z = 0 stays, i comes down onto it. Positions are the exact integral
    of the velocities (the state a velocity-Verlet step would give).
    """
    r_i = 1.0e-3
    r_j = 0.9e-3 if kind == "sphere-sphere" else 0.0
    phases = [(n_approach, (0.0, 0.0, -speed), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
              (n_shear, (speed, 0.0, 0.0), (0.0, spin, 0.0), (0.5 * spin, 0.0, -spin)),
              (n_retract, (0.0, 0.0, speed), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))]
    v_mov, w_i, w_j = [], [], []
    for n, v, wi, wj in phases:
        v_mov += [v] * n
        w_i += [wi] * n
        w_j += [wj] * n
    v_mov = np.array(v_mov)
    gap0 = 0.2e-6
    start = np.array([0.0, 0.0, r_i + r_j + gap0]) if kind == "sphere-sphere" else \
        np.array([0.0, 0.0, r_i + gap0])
    x_mov = start + np.cumsum(v_mov * dt, axis=0)
    s = len(v_mov)
    zero = np.zeros((s, 3))
    if kind == "sphere-sphere":
        return Path_(kind, r_i, r_j, dt, zero, zero, np.array(w_i), x_mov, v_mov, np.array(w_j))
    return Path_(kind, r_i, r_j, dt, x_mov, v_mov, np.array(w_i), zero, zero, zero)


def _decompose(path: Path_, f_i: np.ndarray, t_i: np.ndarray, arm: np.ndarray):
    """(F_n, F_t, M_roll) per step from the total force and torque on i.

    n points from i towards j (or the plane); F_n > 0 is repulsive; the rolling torque is
    what remains of the torque after the tangential force's, arm × (n × F_t).
    """
    if path.kind == "sphere-sphere":
        d = path.x_j - path.x_i
        n = d / np.linalg.norm(d, axis=1)[:, None]
    else:
        n = np.tile([0.0, 0.0, -1.0], (path.steps, 1))
    fn = -np.sum(f_i * n, axis=1)
    ft = f_i + fn[:, None] * n
    m_roll = t_i - arm[:, None] * np.cross(n, ft)
    return fn, ft, m_roll


# --------------------------------------------------------------------------- demcal


def run_demcal(path: Path_, law: Law, contact="lammps_jkr") -> dict:
    """Force, tangential force and rolling torque on i per step, from demcal's engine."""
    from demcal.dem.materials import InteractionPair, Material
    from demcal.dem.simulation import ParticleSet, Simulation
    from demcal.dem.walls import PlaneWall

    mat = Material("m", law.density, law.shear_modulus, law.poisson)
    pair = InteractionPair(("m", "m"), None, law.static_friction, law.rolling_friction,
                           law.surface_energy, eta_n0=law.eta_n0,
                           rolling_stiffness=law.rolling_stiffness,
                           rolling_damping_coefficient=law.rolling_damping_coefficient)
    plane = path.kind == "sphere-plane"
    if plane:
        parts = ParticleSet(path.x_i[:1].copy(), np.array([path.r_i]), "m")
        walls = [PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "m")]
    else:
        parts = ParticleSet(np.vstack([path.x_i[0], path.x_j[0]]),
                            np.array([path.r_i, path.r_j]), "m")
        walls = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulation([mat], [pair], parts, walls, dt=path.dt, gravity=(0.0, 0.0, 0.0),
                         contact=contact, skin=0.2e-3)
    f_i = np.zeros((path.steps, 3))
    t_i = np.zeros((path.steps, 3))
    sim.record_pair_forces = True      # the pair's own row: force and torques on i
    threads = sim._threads(1)
    threads.__enter__()
    for s in range(path.steps):
        sim._x[0] = path.x_i[s]
        sim._v[0] = path.v_i[s]
        sim._w[0] = path.w_i[s]
        if not plane:
            sim._x[1] = path.x_j[s]
            sim._v[1] = path.v_j[s]
            sim._w[1] = path.w_j[s]
        sim._forces()
        if plane:
            f_i[s] = sim._acc[0] * sim._mass[0]
            t_i[s] = sim._alpha[0] * sim._inertia[0]
        else:
            f_i[s] = sim._pf[0]
            t_i[s] = path.r_i * sim._pc[0] + sim._pm[0]
    threads.__exit__(None, None, None)
    fn, ft, mr = _decompose(path, f_i, t_i, np.full(path.steps, path.r_i))
    return {"fn": fn, "ft": ft, "mr": mr}


# --------------------------------------------------------------------------- LAMMPS


def run_lammps(path: Path_, law: Law) -> dict:
    """The same from LAMMPS (Python module, one process)."""
    import lammps

    lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
    try:
        version = lmp.version()
        model = law.lammps_model()
        cmds = ["units si", "atom_style sphere", "atom_modify map array sort 0 0",
                "boundary f f f", "newton off", "comm_modify vel yes",
                "region box block -0.01 0.01 -0.01 0.01 -0.01 0.01",
                "create_box 1 box",
                f"create_atoms 1 single {path.x_i[0][0]:.17g} {path.x_i[0][1]:.17g} "
                f"{path.x_i[0][2]:.17g}",
                f"set atom 1 diameter {2 * path.r_i!r} density {law.density!r}"]
        if path.kind == "sphere-sphere":
            cmds += [f"create_atoms 1 single {path.x_j[0][0]:.17g} {path.x_j[0][1]:.17g} "
                     f"{path.x_j[0][2]:.17g}",
                     f"set atom 2 diameter {2 * path.r_j!r} density {law.density!r}"]
        cmds += ["neighbor 0.5e-3 bin", "neigh_modify every 1 delay 0 check no",
                 "pair_style granular", f"pair_coeff * * {model}"]
        if path.kind == "sphere-plane":
            cmds.append(f"fix wall all wall/gran granular {model} zplane 0.0 NULL")
        cmds.append(f"timestep {path.dt!r}")
        for c in cmds:
            lmp.command(c)
        f_i = np.zeros((path.steps, 3))
        t_i = np.zeros((path.steps, 3))
        for s in range(path.steps):
            x = lmp.numpy.extract_atom("x")
            v = lmp.numpy.extract_atom("v")
            w = lmp.numpy.extract_atom("omega")
            x[0], v[0], w[0] = path.x_i[s], path.v_i[s], path.w_i[s]
            if path.kind == "sphere-sphere":
                x[1], v[1], w[1] = path.x_j[s], path.v_j[s], path.w_j[s]
            lmp.command("run 1 pre no post no" if s else "run 1 post no")
            f_i[s] = lmp.numpy.extract_atom("f")[0]
            t_i[s] = lmp.numpy.extract_atom("torque")[0]
    finally:
        lmp.close()
    if path.kind == "sphere-sphere":
        d = np.linalg.norm(path.x_j - path.x_i, axis=1)
        delta = path.r_i + path.r_j - d
        arm = path.r_i - 0.5 * delta          # LAMMPS's lever arm of the tangential force
    else:
        arm = np.full(path.steps, path.r_i)
    fn, ft, mr = _decompose(path, f_i, t_i, arm)
    return {"fn": fn, "ft": ft, "mr": mr, "version": version}


# --------------------------------------------------------------------------- compare


def compare(path: Path_, ours: dict, ref: dict) -> dict:
    """Worst step of each quantity: |ours - ref| against max(1e-6 |ref|, floor)."""
    out = {}
    for key, floor in (("fn", FORCE_FLOOR), ("ft", FORCE_FLOOR), ("mr", FORCE_FLOOR * path.r_i)):
        a = ours[key].reshape(path.steps, -1)
        b = ref[key].reshape(path.steps, -1)
        diff = np.linalg.norm(a - b, axis=1)
        size = np.linalg.norm(b, axis=1)
        allowed = np.maximum(REL_TOL * size, floor)
        ratio = diff / allowed
        worst = int(np.argmax(ratio))
        out[key] = {"worst_step": worst, "worst_ratio": float(ratio[worst]),
                    "abs_diff": float(diff[worst]), "ref": float(size[worst]),
                    "max_rel": float(np.max(diff / np.maximum(size, floor))),
                    "largest": float(size.max()), "passed": bool(np.all(ratio <= 1.0))}
    out["in_contact_steps"] = int(np.sum(np.abs(ref["fn"]) > 0))
    out["steps"] = path.steps
    return out


def force_for_force(law: Law | None = None) -> dict:
    """Run both paths in both engines; the comparison per path.

    ``control``: the sphere-sphere path with demcal's EDEM friction limit and tangential
    spring in place of LAMMPS's (everything else ``lammps_jkr``) — the comparison must see
    that difference, or it would prove nothing.
    """
    from demcal.dem.slots import PRESETS

    law = law or Law()
    report = {"law": law.__dict__, "paths": {}}
    for kind in ("sphere-sphere", "sphere-plane"):
        path = make_path(kind)
        ref = run_lammps(path, law)
        ours = run_demcal(path, law)
        report["lammps_version"] = ref["version"]
        report["paths"][kind] = compare(path, ours, ref)
        if kind == "sphere-sphere":
            edem_limits = PRESETS["lammps_jkr"].__class__(
                **{**PRESETS["lammps_jkr"].__dict__, "friction_limit": "repulsive",
                   "tangential": "mindlin"})
            other = compare(path, run_demcal(path, law, edem_limits), ref)
            report["control"] = {k: other[k]["max_rel"] for k in ("fn", "ft", "mr")}
    report["passed"] = all(q["passed"] for p in report["paths"].values()
                           for k, q in p.items() if isinstance(q, dict))
    return report


def _ensure_lammps_env() -> None:
    """Re-execute with the venv's lib/ on LD_LIBRARY_PATH (LAMMPS's MPI library)."""
    from lammps_setup import ensure_library_path   # benchmarks/lammps_setup.py

    ensure_library_path()


def _markdown(rep: dict) -> str:
    from datetime import datetime, timezone

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [f"Run {datetime.now(timezone.utc):%Y-%m-%d %H:%M UTC}, LAMMPS "
             f"{rep['lammps_version']} (PyPI), `python benchmarks/cross_lammps/force_for_force.py`"
             f" (load average {load:.1f}; no timing here).",
             f"Law: `pair_style granular {Law(**rep['law']).lammps_model()}` against demcal "
             "`contact = \"lammps_jkr\"`; prescribed approach / shear with spin / retract "
             "past pull-off, one force evaluation per step (dt = 1 µs).",
             "", "| path | steps (in contact) | quantity | largest | worst rel. diff | "
             "within 1e-6 (floor 1e-12 N) |", "|---|---:|---|---:|---:|---|"]
    names = {"fn": "normal force (N)", "ft": "tangential force (N)",
             "mr": "rolling torque (N·m)"}
    for kind, p in rep["paths"].items():
        for key in ("fn", "ft", "mr"):
            q = p[key]
            lines.append(f"| {kind} | {p['steps']} ({p['in_contact_steps']}) | {names[key]} | "
                         f"{q['largest']:.3g} | {q['max_rel']:.2g} | "
                         f"{'yes' if q['passed'] else 'NO'} |")
    ctrl = rep["control"]
    lines += ["", "Result: " + ("**every step of both paths matches**." if rep["passed"] else
                                "**mismatch** (see the table)."),
              f"Control: the same sphere-sphere path with EDEM's friction limit (μ F_rep) and "
              f"Mindlin spring reset in demcal differs by up to {ctrl['ft']:.2g} (tangential "
              f"force) and {ctrl['mr']:.2g} (rolling torque) relative: the comparison sees a "
              f"change of law."]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    ap.add_argument("--no-write", action="store_true", help="do not update RESULTS.md")
    args = ap.parse_args()
    _ensure_lammps_env()
    rep = force_for_force()
    if args.json:
        print(json.dumps(rep, indent=1))
    else:
        print(_markdown(rep))
    if not args.no_write:
        from results import update_section

        update_section(SECTION, _markdown(rep))
    return 0 if rep["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
