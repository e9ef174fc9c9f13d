"""A stand-in simulator for the command scene (docs/calibrate.md): a known response surface.

    python surface.py PARAMS_JSON OUT_DIR [--noise SD] [--sleep S]
                      [--mode ok|fail|hang|garbage|particles] [--misbehave-above MU_R]

Reads ``params.json`` (``parameters``: mu_s, mu_r, gamma, mu_w; ``seed``) and writes
``OUT_DIR/result.json`` with ``angle_deg`` (the quadratic below plus Gaussian noise of sd
``--noise`` degrees drawn from the run's seed) and ``height_diameter_deg`` (a second,
smaller response). Missing parameters take the centre of their range. The other modes
misbehave on purpose, for the tests: exit 3, sleep forever, write garbage, or write
particle positions (a cone of spheres) for demcal to measure; with ``--misbehave-above``
only runs with mu_r above that value misbehave. ``--sleep`` makes each run take S seconds.

    AoR = 40 + 6 a + 4 b + 1.5 a b − 2 a² − 1 b² + 0.5 c      (degrees)

with a, b, c the coded (−1..1) values of mu_r in [0.05, 0.2], gamma in [0.03, 0.1] J/m²
and mu_s in [0.2, 1.0]; mu_w (wall friction) has no effect.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

RANGES = {"mu_r": (0.05, 0.2), "gamma": (0.03, 0.1), "mu_s": (0.2, 1.0), "mu_w": (0.3, 0.8)}
COEF = {"1": 40.0, "a": 6.0, "b": 4.0, "ab": 1.5, "aa": -2.0, "bb": -1.0, "c": 0.5}


def coded(params: dict, name: str) -> float:
    lo, hi = RANGES[name]
    v = float(params.get(name, 0.5 * (lo + hi)))
    return (v - 0.5 * (lo + hi)) / (0.5 * (hi - lo))


def surface(params: dict) -> float:
    a, b, c = coded(params, "mu_r"), coded(params, "gamma"), coded(params, "mu_s")
    return (COEF["1"] + COEF["a"] * a + COEF["b"] * b + COEF["ab"] * a * b + COEF["aa"] * a * a
            + COEF["bb"] * b * b + COEF["c"] * c)


def cone(angle_deg: float, radius_m: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """Spheres filling a cone of slope ``angle_deg`` on z = 0 (a heap for demcal to measure)."""
    r = 0.5e-3
    base = 0.012
    h = base * math.tan(math.radians(angle_deg))
    pts = []
    for z in np.arange(r, h, 2 * r):
        rz = base * (1 - z / h)
        for x in np.arange(-rz, rz + 1e-12, 2 * r):
            for y in np.arange(-rz, rz + 1e-12, 2 * r):
                if x * x + y * y <= rz * rz:
                    pts.append((x, y, z))
    x = np.array(pts) + rng.normal(0, 0.05 * r, (len(pts), 3))
    return x, np.full(len(x), r)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("params")
    ap.add_argument("out")
    ap.add_argument("--noise", type=float, default=0.3)
    ap.add_argument("--mode", default="ok", choices=["ok", "fail", "hang", "garbage", "particles"])
    ap.add_argument("--misbehave-above", type=float, default=None)
    ap.add_argument("--sleep", type=float, default=0.0)
    a = ap.parse_args()
    spec = json.loads(Path(a.params).read_text())
    params, seed = spec["parameters"], int(spec["seed"])
    out = Path(a.out)
    mode = a.mode
    if a.misbehave_above is not None and float(params.get("mu_r", 0.0)) <= a.misbehave_above:
        mode = "ok"
    time.sleep(a.sleep)
    if mode == "fail":
        print("surface.py: the solver diverged (a test failure)", file=sys.stderr)
        return 3
    if mode == "hang":
        time.sleep(3600)
    if mode == "garbage":
        (out / "result.json").write_text("{not json")
        return 0
    rng = np.random.default_rng(seed)
    aor = surface(params) + rng.normal(0.0, a.noise)
    if mode == "particles":
        x, radius = cone(aor, 0.012, rng)
        np.savez(out / "particles.npz", x=x, radius=radius)
        return 0
    hd = 0.8 * aor + rng.normal(0.0, a.noise)
    (out / "result.json").write_text(json.dumps({"responses": {"angle_deg": aor, "height_diameter_deg": hd}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
