"""Where a sphere may be placed: inside the domain box, clear of the walls and of the others.

One check for the two moments spheres enter a run: the start (:class:`Simulation`'s
constructor, where a problem is a one-line error naming the particle) and an insertion
during the run (:meth:`Simulation.insert`, where the caller may choose to skip the spheres
that do not fit). A sphere does not fit when

- its centre lies outside the domain box (it would be removed at once);
- its centre lies behind a plane wall (signed distance < 0: it would be launched through);
- it overlaps a wall element by more than ``tolerance`` of its radius, ``r - d > tol · r``;
- it overlaps another sphere by more than ``tolerance`` of the smaller radius,
  ``r_i + r_j - |x_i - x_j| > tol · min(r_i, r_j)`` (two spheres at one position overlap by
  100 %). A Hertz contact at such an overlap stores an elastic energy far beyond what the
  time step resolves, so the run would explode.

Spheres placed together are checked against each other too; with the skip policy the later
one of an overlapping pair gives way, in order.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.spatial import cKDTree

from demcal.dem.walls import PLANE, WallArrays, wall_distance

__all__ = ["OVERLAP_TOLERANCE", "placement_problems"]

#: Largest accepted initial overlap, as a fraction of the (smaller) radius: "a few percent".
OVERLAP_TOLERANCE = 0.05

_KIND_NAMES = {0: "plane", 1: "disc", 2: "cylinder", 3: "cone", 4: "mesh"}


@numba.njit(cache=True, error_model="numpy")
def wall_overlaps(x, radius, kind, params, bounds):
    """Worst wall overlap of each sphere, as a fraction of its radius.

    Returns ``(ratio, elem)``: ``ratio[i] = max_e (r_i - d_ie) / r_i`` over the elements
    ``e`` whose bounds (grown by ``r_i``) reach the sphere (every plane), with ``d`` the signed distance
    of a plane (so a centre behind a plane gives a ratio above 1), and the element ``elem[i]``
    (-1 when no element is near).
    """
    n = x.shape[0]
    ratio = np.full(n, -np.inf)
    elem = np.full(n, -1, np.int64)
    for i in range(n):
        r = radius[i]
        for e in range(kind.shape[0]):
            # a plane reaches everything behind it, whatever its bounds say
            if kind[e] != PLANE and (x[i, 0] < bounds[e, 0] - r or x[i, 0] > bounds[e, 3] + r
                    or x[i, 1] < bounds[e, 1] - r or x[i, 1] > bounds[e, 4] + r
                    or x[i, 2] < bounds[e, 2] - r or x[i, 2] > bounds[e, 5] + r):
                continue
            d, _, _, _ = wall_distance(kind[e], params[e], x[i, 0], x[i, 1], x[i, 2])
            q = (r - d) / r
            if q > ratio[i]:
                ratio[i] = q
                elem[i] = e
    return ratio, elem


def placement_problems(x, radius, ids, walls: WallArrays, domain_lo, domain_hi, *,
                       others: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                       tolerance: float = OVERLAP_TOLERANCE) -> dict[int, str]:
    """The spheres among ``x`` (K, 3) m, ``radius`` (K,) m that do not fit, with the reason.

    ``ids`` (K,) name the spheres in the messages; ``others`` = (centres, radii, ids) of the
    spheres already in the run. Returns ``{k: "particle 12 ..."}`` for each sphere ``k``
    that does not fit (its first problem), checking in this order: domain box, walls, the
    spheres already there, the spheres placed before it in ``x``.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    r = np.ascontiguousarray(radius, dtype=np.float64)
    bad: dict[int, str] = {}

    out = np.flatnonzero(np.any((x < domain_lo) | (x > domain_hi), axis=1))
    for k in out:
        bad[int(k)] = (f"particle {ids[k]} at ({x[k, 0]:.4g}, {x[k, 1]:.4g}, {x[k, 2]:.4g}) m "
                       "is outside the domain box")

    if len(walls):
        ratio, elem = wall_overlaps(x, r, walls.kind, walls.params, walls.bounds)
        for k in np.flatnonzero(ratio > tolerance):
            if int(k) in bad:
                continue
            e = int(elem[k])
            w, kind = int(walls.wall[e]), _KIND_NAMES.get(int(walls.kind[e]), "wall")
            if walls.kind[e] == PLANE and ratio[k] > 1.0:
                bad[int(k)] = f"particle {ids[k]} is behind plane wall {w}"
            else:
                bad[int(k)] = (f"particle {ids[k]} overlaps wall {w} ({kind}) by "
                               f"{100 * min(ratio[k], 1.0):.0f} % of its radius")

    def overlap(d, ra, rb):
        return (ra + rb - d) / np.minimum(ra, rb)

    if others is not None and len(others[1]):
        xo, ro, io = (np.asarray(a) for a in others)
        tree = cKDTree(xo)
        reach = float(r.max() + ro.max())
        for k, near in enumerate(tree.query_ball_point(x, reach)):
            if k in bad or not near:
                continue
            near = np.asarray(near)
            d = np.linalg.norm(xo[near] - x[k], axis=1)
            q = overlap(d, r[k], ro[near])
            worst = int(np.argmax(q))
            if q[worst] > tolerance:
                bad[k] = _pair_message(io[near[worst]], ids[k], q[worst], d[worst])

    if len(r) > 1:
        pairs = cKDTree(x).query_pairs(2.0 * float(r.max()), output_type="ndarray")
        if len(pairs):
            a, b = pairs.min(axis=1), pairs.max(axis=1)
            d = np.linalg.norm(x[a] - x[b], axis=1)
            q = overlap(d, r[a], r[b])
            hit = q > tolerance
            a, b, q, d = a[hit], b[hit], q[hit], d[hit]
            for t in np.lexsort((a, b)):      # by the later sphere: earlier ones are final
                ka, kb = int(a[t]), int(b[t])
                if ka not in bad and kb not in bad:
                    bad[kb] = _pair_message(ids[ka], ids[kb], q[t], d[t])
    return dict(sorted(bad.items()))


def _pair_message(i, j, q: float, d: float) -> str:
    i, j = sorted((int(i), int(j)))
    if d == 0.0:
        return f"particles {i} and {j} are at the same position"
    return f"particles {i} and {j} overlap by {100 * q:.0f} % of the smaller radius"
