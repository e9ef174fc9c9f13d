"""Record and compare the engine's final states, bit for bit, across a refactor.

Runs a few deterministic scenes and saves each one's final positions, velocities and
angular velocities (m, m/s, rad/s) to one ``.npz``; ``--compare`` runs them again and
checks every array with ``np.array_equal`` (no tolerance: a refactor that only moves code
must not change one bit on the same machine, build and thread count).

Scenes (together well under a minute on one core after the kernels are compiled):

- ``bounce``: ``examples/scenes/bounce.toml`` (one ball on a plane, 0.6 s);
- ``pile``: 60 cohesive spheres dropped into a cylinder on a plane, type C rolling, with a
  checkpoint written half-way and the run resumed from it (save/load on the path);
- ``pour_factory``: the quick preset's factory pour, cut to 400 spheres and 0.12 s
  (insertion into the running engine, removal below the box);
- ``pour_packed``: the quick preset's packed fill, 250 spheres, 0.05 s.

    NUMBA_NUM_THREADS=1 PYTHONPATH=src python benchmarks/engine_states.py --record /tmp/ref.npz
    NUMBA_NUM_THREADS=1 PYTHONPATH=src python benchmarks/engine_states.py --compare /tmp/ref.npz
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _final(sim) -> dict[str, np.ndarray]:
    return {"x": sim.positions.copy(), "v": sim.velocities.copy(),
            "omega": sim.angular_velocities.copy(), "t": np.array([sim.time]),
            "steps": np.array([sim.step_count])}


def scene_bounce() -> dict[str, np.ndarray]:
    from demcal.config.scene import build_simulation, load_scene

    scene = load_scene(ROOT / "examples" / "scenes" / "bounce.toml")
    sim = build_simulation(scene)
    sim.run(scene.simulation.t_end)
    return _final(sim)


def scene_pile() -> dict[str, np.ndarray]:
    from demcal.dem.materials import InteractionPair, Material
    from demcal.dem.simulation import ParticleSet, Simulation
    from demcal.dem.walls import CylinderWall, PlaneWall

    rng = np.random.default_rng(7)
    n = 60
    g = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(4), indexing="ij"), -1).reshape(-1, 3)[:n]
    pos = (g - 1.5) * 2.6e-3 + np.array([0.0, 0.0, 8e-3]) + rng.uniform(-1e-4, 1e-4, (n, 3))
    pos[:, 2] = g[:, 2] * 2.6e-3 + 2e-3
    rad = rng.uniform(0.9e-3, 1.1e-3, n)
    mats = [Material("p", density=1500.0, shear_modulus=1e6, poisson=0.3),
            Material("steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)]
    inter = [InteractionPair(("p", "p"), restitution=0.4, static_friction=0.6, rolling_friction=0.1,
                             surface_energy=0.05),
             InteractionPair(("p", "steel"), restitution=0.5, static_friction=0.5,
                             rolling_friction=0.1)]
    walls = [PlaneWall(point=np.array([0.0, 0.0, 0.0]), normal=np.array([0.0, 0.0, 1.0]), material="steel"),
             CylinderWall(center=np.array([0.0, 0.0, 0.015]), axis=np.array([0.0, 0.0, 1.0]), radius=7e-3,
                      length=0.03, material="steel")]
    ps = ParticleSet(position=pos, radius=rad, material="p",
                     velocity=rng.normal(0, 0.05, (n, 3)))
    sim = Simulation(mats, inter, ps, walls, dt_rayleigh_fraction=0.1, rolling_model="C")
    sim.run(0.02)
    with tempfile.TemporaryDirectory() as d:
        ck = Path(d) / "ck.npz"
        sim.save_checkpoint(ck)
        sim = Simulation.load_checkpoint(ck)
    sim.run(0.04)
    return _final(sim)


def _pour(fill: str, count: int, t_end: float) -> dict[str, np.ndarray]:
    from demcal.config.repose import build_config
    from demcal.scenes.repose import simulate_pour

    cfg = build_config({"particles": {"count": count, "fill": fill},
                        "run": {"t_end": t_end, "output_every": t_end / 4}}, preset="quick")
    with tempfile.TemporaryDirectory() as d:
        pour = simulate_pour(cfg, Path(d))
        with np.load(Path(d) / "trajectory.npz") as tr:
            out = {k: np.asarray(tr[k][-1]) for k in ("x", "v", "omega")}
            out["t_frames"] = np.asarray(tr["t"])
    out["position"] = pour.position
    out["radius"] = pour.radius
    out["steps"] = np.array([pour.steps, pour.n_removed, pour.n_inserted])
    return out


SCENES = {
    "bounce": scene_bounce,
    "pile": scene_pile,
    "pour_factory": lambda: _pour("factory", 400, 0.12),
    "pour_packed": lambda: _pour("packed", 250, 0.05),
}


def run_all() -> dict[str, np.ndarray]:
    states: dict[str, np.ndarray] = {}
    for name, fn in SCENES.items():
        t0 = time.perf_counter()
        for k, v in fn().items():
            states[f"{name}/{k}"] = np.asarray(v)
        print(f"{name}: {time.perf_counter() - t0:.1f} s", flush=True)
    return states


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--record", type=Path, help="write the states to this .npz")
    g.add_argument("--compare", type=Path, help="compare with the states in this .npz")
    a = ap.parse_args(argv)
    states = run_all()
    if a.record:
        np.savez(a.record, **states)
        print(f"recorded {len(states)} arrays to {a.record}")
        return 0
    with np.load(a.compare) as ref:
        keys = set(ref.files) | set(states)
        bad = [k for k in sorted(keys)
               if k not in ref.files or k not in states
               or not np.array_equal(ref[k], states[k], equal_nan=True)]
    if bad:
        print("DIFFERENT: " + ", ".join(bad))
        return 1
    print(f"bit-identical: {len(keys)} arrays")
    return 0


if __name__ == "__main__":
    sys.exit(main())
