"""Generate the dense packing of the engine benchmark (run once; the result is committed).

Method (O'Hern et al., Phys. Rev. E 68, 011306, 2003, "jamming at zero temperature"): spheres
with the benchmark's radii (mean 1 mm, sd 0.1 mm, truncated at ±3 sd) are placed at random in
a box with hard walls at a low packing fraction, then the box is compressed in small steps;
after each step the harmonic overlap energy  U = Σ (overlap)²  (pairs and walls) is minimised
with FIRE (Bitzek et al., PRL 97, 170201, 2006). Below jamming the minimum has no overlap;
compression stops once the minimised packing carries a mean pair overlap of
``--overlap`` × mean radius, i.e. just above jamming, where each sphere touches about six
others (isostatic). This costs a few minutes of numpy once, against hours for settling 50,000
spheres by DEM.

Output: ``benchmarks/data/packing_N.npz`` (compressed): ``position`` (N, 3) m, ``radius``
(N,) m, ``box`` (3,) m (walls at 0 and box on each axis), ``seed``.

    python benchmarks/make_packing.py --n 50000    # ~3 min; the committed file: φ = 0.626,
                                                   # 6.03 contacts/particle, overlap 3.5e-3 R
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba
import numpy as np
from scipy.spatial import cKDTree

DATA = Path(__file__).resolve().parent / "data"


def truncated_normal(rng, n, mean, sd, k=3.0):
    z = rng.standard_normal(n)
    bad = np.abs(z) > k
    while bad.any():
        z[bad] = rng.standard_normal(int(bad.sum()))
        bad = np.abs(z) > k
    return mean + sd * z


@numba.njit(cache=True)
def _forces(x, r, pairs, box, force):
    """Harmonic overlap forces (gradient of ½Σov²); returns (energy, contacts, Σ overlap)."""
    force[:] = 0.0
    energy = 0.0
    n_contacts = 0
    sum_ov = 0.0
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        dz = x[j, 2] - x[i, 2]
        dist = np.sqrt(dx * dx + dy * dy + dz * dz)
        ov = r[i] + r[j] - dist
        if ov > 0.0:
            s = ov / dist
            force[j, 0] += s * dx
            force[j, 1] += s * dy
            force[j, 2] += s * dz
            force[i, 0] -= s * dx
            force[i, 1] -= s * dy
            force[i, 2] -= s * dz
            energy += 0.5 * ov * ov
            n_contacts += 1
            sum_ov += ov
    for i in range(x.shape[0]):  # walls at 0 and box on each axis
        for a in range(3):
            lo = r[i] - x[i, a]
            if lo > 0.0:
                force[i, a] += lo
                energy += 0.5 * lo * lo
            hi = x[i, a] + r[i] - box[a]
            if hi > 0.0:
                force[i, a] -= hi
                energy += 0.5 * hi * hi
    return energy, n_contacts, sum_ov


class Overlaps:
    """Harmonic overlap forces with a Verlet pair list (rebuilt when particles move far)."""

    def __init__(self, radius, box, skin):
        self.r = radius
        self.box = np.asarray(box, float)
        self.skin = skin
        self.pairs = None
        self.x_ref = None
        self.force = np.zeros((radius.size, 3))

    def __call__(self, x):
        if self.pairs is None or np.max(np.abs(x - self.x_ref)) > 0.5 * self.skin:
            tree = cKDTree(x)
            self.pairs = tree.query_pairs(2 * self.r.max() + self.skin, output_type="ndarray")
            self.x_ref = x.copy()
        energy, n_contacts, sum_ov = _forces(x, self.r, self.pairs, self.box, self.force)
        return self.force, energy, n_contacts, sum_ov


def fire(x, overlaps, *, f_tol, max_steps, dt0=0.1, verbose=False):
    """FIRE minimisation of the overlap energy (Bitzek et al. 2006): (x, contacts, Σ overlap, steps)."""
    v = np.zeros_like(x)
    dt, alpha, n_pos = dt0, 0.1, 0
    for step in range(max_steps):
        f, energy, n_contacts, sum_ov = overlaps(x)
        fmax = np.max(np.abs(f))
        if fmax < f_tol:
            break
        if verbose and step % 2000 == 0:
            print(f"  FIRE step {step}: max force {fmax:.2e}, contacts/particle "
                  f"{2 * n_contacts / len(x):.2f}, mean overlap "
                  f"{sum_ov / max(n_contacts, 1):.2e}", flush=True)
        p = np.sum(f * v)
        if p > 0:
            v = (1 - alpha) * v + alpha * np.linalg.norm(v) / np.linalg.norm(f) * f
            n_pos += 1
            if n_pos > 5:
                dt = min(dt * 1.1, 10 * dt0)
                alpha *= 0.99
        else:
            v[:] = 0.0
            dt *= 0.5
            alpha, n_pos = 0.1, 0
        v += dt * f
        x = x + dt * v
    return x, n_contacts, sum_ov, step + 1


def make_packing(n, seed=1, overlap=2e-3, phi=0.62, verbose=True, f_tol=0.05, max_steps=4000, band=2.0):
    """Jam n spheres in a cubic box; return (x, r, box, phi, contacts per particle), SI units.

    Random start at packing fraction ``phi`` (a quench from a random state, O'Hern 2003),
    FIRE minimisation, then small compressions / decompressions (warm started) until the mean
    overlap of the contacts lies within a factor ``band`` of ``overlap`` × mean radius. Each
    minimisation stops when no force exceeds ``f_tol`` × the target overlap (units: overlap
    stiffness 1) or after ``max_steps``; the DEM run relaxes what is left.
    """
    rng = np.random.default_rng(seed)
    r = truncated_normal(rng, n, 1e-3, 1e-4)
    r_u = r / 1e-3  # lengths in units of the mean radius
    vol = float(np.sum(4.0 / 3.0 * np.pi * r_u**3))
    side = (vol / phi) ** (1 / 3)
    x = rng.uniform(0.0, side, size=(n, 3))
    t0 = time.perf_counter()
    for _ in range(60):
        overlaps = Overlaps(r_u, [side] * 3, skin=0.4)
        x, n_contacts, sum_ov, steps = fire(x, overlaps, f_tol=f_tol * overlap,
                                            max_steps=max_steps, verbose=verbose)
        mean_ov = sum_ov / max(n_contacts, 1)
        z = 2 * n_contacts / n
        if verbose:
            print(f"phi {phi:.4f}: {steps} FIRE steps, contacts/particle {z:.2f}, mean overlap "
                  f"{mean_ov:.2e} R ({time.perf_counter() - t0:.0f} s)", flush=True)
        if overlap / band <= mean_ov <= band * overlap and z >= 5.5:
            break
        # Overlap grows about linearly with phi - phi_J above jamming; step towards the target.
        if mean_ov < overlap / band or z < 5.5:
            dphi = 0.002 if z < 5.0 else 0.6 * (overlap - mean_ov) if mean_ov > 0 else 0.002
        else:
            dphi = 0.6 * (overlap - mean_ov)
        dphi = float(np.clip(dphi, -0.003, 0.003))
        new_side = (vol / (phi + dphi)) ** (1 / 3)
        x *= new_side / side
        side, phi = new_side, phi + dphi
    else:
        raise RuntimeError("packing did not reach the target overlap")
    return x * 1e-3, r, np.full(3, side * 1e-3), phi, z


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=50000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--overlap", type=float, default=2e-3, help="target mean overlap / R")
    ap.add_argument("--phi", type=float, default=0.626, help="starting packing fraction")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    x, r, box, phi, z = make_packing(args.n, args.seed, args.overlap, args.phi)
    out = args.out or DATA / f"packing_{args.n}.npz"
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, position=x, radius=r, box=box, seed=args.seed)
    print(f"wrote {out}: N = {args.n}, box {box * 1e3} mm, phi = {phi:.4f}, "
          f"contacts/particle {z:.2f}")


if __name__ == "__main__":
    main()
