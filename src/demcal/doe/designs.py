"""Designed experiments: Plackett-Burman, Box-Behnken, steepest ascent.

Design tables are :class:`pandas.DataFrame` with one row per run: the bookkeeping columns
``std_order`` (1-based standard order), ``run_order`` (order to run them in), ``replicate``,
``point_type`` (1 = factorial/edge point, 0 = centre point), ``seed`` (a packing seed, distinct
on every row: DEM is deterministic, so replicated points need their own packing or pure error
is zero), then one column per factor in actual units, then for Plackett-Burman the unused
columns as ``dummy_1``, ``dummy_2``, ... (coded ±1).
"""

from __future__ import annotations

import math
from itertools import combinations
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from pyDOE3 import ff2n

from demcal.doe.factors import DUMMY_PREFIX, Factor, check_factors
from demcal.errors import InputError
from demcal.resources import check_memory

#: First rows of the cyclic Plackett-Burman designs (Plackett & Burman 1946, Biometrika 33,
#: 305-325; also Montgomery, *Design and Analysis of Experiments*, Table 8.23). Row i + 1 is
#: row i shifted cyclically by one place; the last row is all minus.
PB_GENERATORS: dict[int, str] = {
    8: "+++-+--",
    12: "++-+++---+-",
    16: "++++-+-++--+---",
    20: "++--++++-+-+----++-",
    24: "+++++-+-++--++--+-+----",
}

#: Blocks of the Box-Behnken designs for 6 and 7 factors (Box & Behnken 1960, Technometrics
#: 2, 455-475): each block is a 2^3 factorial in its three factors, the others at 0.
#: Three to five factors use every pair of factors (a 2^2 factorial per pair).
BBD_BLOCKS: dict[int, tuple[tuple[int, ...], ...]] = {
    6: ((0, 1, 3), (1, 2, 4), (2, 3, 5), (0, 3, 4), (1, 4, 5), (0, 2, 5)),
    7: ((3, 4, 5), (0, 5, 6), (1, 4, 6), (0, 1, 3), (2, 3, 6), (0, 2, 4), (1, 2, 5)),
}

#: Minitab's default numbers of centre points for Box-Behnken designs of k factors
BBD_DEFAULT_CENTER_POINTS = {3: 3, 4: 3, 5: 6, 6: 6, 7: 6}


def pb_matrix(n_runs: int) -> np.ndarray:
    """Coded Plackett-Burman matrix, shape ``(n_runs, n_runs - 1)``, entries ±1.

    Built from the cyclic generator of :data:`PB_GENERATORS`: row ``i`` (0-based, ``i <
    n_runs - 1``) is the generator shifted right by ``i`` places; the last row is all −1.
    Its columns are orthogonal and balanced: ``X.T @ X = n_runs * I``, column sums 0.
    """
    if n_runs not in PB_GENERATORS:
        raise InputError(f"Plackett-Burman runs must be one of {sorted(PB_GENERATORS)}, got {n_runs}")
    g = np.array([1.0 if c == "+" else -1.0 for c in PB_GENERATORS[n_runs]])
    rows = [np.roll(g, i) for i in range(n_runs - 1)]
    rows.append(-np.ones(n_runs - 1))
    return np.vstack(rows)


def bbd_matrix(n_factors: int, center_points: int | None = None) -> np.ndarray:
    """Coded Box-Behnken matrix for 3 to 7 factors, centre points last.

    3-5 factors: a 2^2 factorial (standard order) on each pair of factors, pairs in
    lexicographic order; 6 and 7 factors: the 2^3 blocks of :data:`BBD_BLOCKS`. Run counts
    without centre points: 12, 24, 40, 48, 56.
    """
    k = int(n_factors)
    if not 3 <= k <= 7:
        raise InputError(f"Box-Behnken designs need 3 to 7 factors, got {k}")
    if center_points is None:
        center_points = BBD_DEFAULT_CENTER_POINTS[k]
    if center_points < 0:
        raise InputError("center_points must be >= 0")
    groups = BBD_BLOCKS.get(k) or tuple(combinations(range(k), 2))
    rows = []
    for group in groups:
        # pyDOE3's ff2n varies its first column slowest; reversed, the first is fastest
        # (Yates' standard order, as Minitab lists it)
        fact = ff2n(len(group))[:, ::-1]
        for r in fact:
            row = np.zeros(k)
            row[list(group)] = r
            rows.append(row)
    rows.extend(np.zeros(k) for _ in range(center_points))
    return np.vstack(rows)


MAX_SEEDS = 2**31 - 1   # packing seeds are distinct integers in [1, 2³¹ − 1]


def check_seed(seed) -> int:
    """A random seed must be a non-negative integer (numpy's generators refuse others)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _check_size(n0: int, n_cols: int, replicates: int, seed, force: bool) -> None:
    """Refuse a design whose table cannot be built: bad seed, too many rows for distinct
    seeds, or more memory than the machine has (``n0`` rows per replicate, ``n_cols`` columns)."""
    if isinstance(replicates, bool) or not isinstance(replicates, (int, np.integer)) or replicates < 1:
        raise InputError(f"replicates must be an integer >= 1, got {replicates!r}")
    check_seed(seed)
    n_rows = n0 * int(replicates)
    if n_rows > MAX_SEEDS:
        raise InputError(f"{n_rows:.3g} runs ({replicates} replicates of {n0}) are more than the "
                         f"{MAX_SEEDS:.3g} distinct packing seeds")
    # 8 bytes a cell, and the copies numpy and pandas make while building and sorting it
    check_memory(4 * 8.0 * n_rows * (n_cols + 6),
                 f"a design of {n_rows:.3g} runs ({replicates} replicates of {n0})",
                 force=force, hint="use fewer replicates or centre points (or --force)")


def _seeds(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.choice(MAX_SEEDS, size=n, replace=False).astype(np.int64) + 1


def _finish(coded: np.ndarray, point_type: np.ndarray, factors: list[Factor], *,
            replicates: int, randomize: bool, seed: int,
            dummies: np.ndarray | None = None) -> pd.DataFrame:
    n0 = coded.shape[0]
    coded = np.tile(coded, (replicates, 1))
    point_type = np.tile(point_type, replicates)
    rng = np.random.default_rng(seed)
    n = coded.shape[0]
    data: dict[str, np.ndarray] = {
        "std_order": np.arange(1, n + 1),
        "run_order": np.arange(1, n + 1),
        "replicate": np.repeat(np.arange(1, replicates + 1), n0),
        "point_type": point_type.astype(int),
        "seed": _seeds(n, rng),
    }
    for j, f in enumerate(factors):
        # exact levels (no rounding from the linear map) for the -1 / 0 / +1 of a design
        cj = coded[:, j]
        data[f.name] = np.select([cj == -1.0, cj == 0.0, cj == 1.0], [f.low, f.middle_level, f.high],
                                 f.to_actual(cj))
    if dummies is not None:
        dummies = np.tile(dummies, (replicates, 1))
        for j in range(dummies.shape[1]):
            data[f"{DUMMY_PREFIX}{j + 1}"] = dummies[:, j].astype(int)
    df = pd.DataFrame(data)
    if randomize:
        # randomise within each replicate, as Minitab does
        order = np.concatenate([rng.permutation(n0) + r * n0 for r in range(replicates)])
        df["run_order"] = np.argsort(order) + 1
        df = df.sort_values("run_order", kind="stable").reset_index(drop=True)
    return df


def plackett_burman(factors: Sequence[Factor], n_runs: int | None = None, *,
                    center_points: int = 0, replicates: int = 1,
                    randomize: bool = False, seed: int = 0, force: bool = False) -> pd.DataFrame:
    """Plackett-Burman screening design.

    Parameters
    ----------
    factors : sequence of Factor
        Up to ``n_runs - 1`` factors; the remaining columns become ``dummy_*`` columns
        whose contrasts estimate error.
    n_runs : {8, 12, 16, 20, 24}, optional
        Runs per replicate; default the smallest that holds the factors.
    center_points : int
        Centre runs added to each replicate (all factors at their middle level); they give
        pure error (with distinct seeds) and a curvature check.
    replicates : int
        Copies of the whole design, each row with its own packing ``seed``.
    randomize : bool
        Randomise the run order within each replicate (reproducible with ``seed``).
    seed : int
        Seed of the random generator for run order and packing seeds (non-negative).
    force : bool
        Build a table that needs more than half the available memory anyway.

    Returns
    -------
    DataFrame
        Design table (see module docstring).
    """
    factors = check_factors(factors)
    k = len(factors)
    if n_runs is None:
        fits = [n for n in sorted(PB_GENERATORS) if n - 1 >= k]
        if not fits:
            raise InputError(f"{k} factors need more than the {max(PB_GENERATORS)} runs available")
        n_runs = fits[0]
    if k > n_runs - 1:
        raise InputError(f"a {n_runs}-run Plackett-Burman design holds at most {n_runs - 1} factors, got {k}")
    if center_points < 0:
        raise InputError("center_points must be >= 0")
    _check_size(n_runs + center_points, 2 * n_runs, replicates, seed, force)
    m = pb_matrix(n_runs)
    m = np.vstack([m, np.zeros((center_points, n_runs - 1))])
    point_type = np.r_[np.ones(n_runs), np.zeros(center_points)]
    dummies = m[:, k:] if k < n_runs - 1 else None
    return _finish(m[:, :k], point_type, factors, replicates=replicates,
                   randomize=randomize, seed=seed, dummies=dummies)


def box_behnken(factors: Sequence[Factor], center_points: int | None = None, *,
                replicates: int = 1, randomize: bool = False, seed: int = 0,
                force: bool = False) -> pd.DataFrame:
    """Box-Behnken response-surface design for 3 to 7 factors.

    Parameters
    ----------
    factors : sequence of Factor
        3 to 7 factors; their middle levels are used for the 0 level.
    center_points : int, optional
        Centre runs per replicate; default as Minitab (3, 3, 6, 6, 6 for k = 3..7). Each gets
        a distinct packing ``seed``; with identical seeds DEM replicates are identical and
        lack of fit cannot be tested.
    replicates, randomize, seed, force
        As in :func:`plackett_burman`.
    """
    factors = check_factors(factors)
    k = len(factors)
    cp = BBD_DEFAULT_CENTER_POINTS.get(k, 6) if center_points is None else max(int(center_points), 0)
    _check_size(2 * k * (k - 1) + cp, 2 * k, replicates, seed, force)   # 2k(k−1) ≥ the edge runs
    m = bbd_matrix(len(factors), center_points)
    point_type = (np.abs(m).sum(axis=1) > 0).astype(int)
    return _finish(m, point_type, factors, replicates=replicates, randomize=randomize, seed=seed)


def steepest_ascent(coefficients: Mapping[str, float], factors: Sequence[Factor], *,
                    n_steps: int = 5, step: float = 0.5, direction: float = 1.0,
                    base: Mapping[str, float] | None = None, stay_in_box: bool = True) -> pd.DataFrame:
    """Path of steepest ascent (or descent) from a first-order model in coded units.

    The path moves each factor in proportion to its coded coefficient:
    ``Δx_j = direction * step * b_j / max_i |b_i|`` per step (Montgomery, §11.2), so the
    factor with the largest effect moves ``step`` coded units per step.

    Parameters
    ----------
    coefficients : mapping
        Coded first-order coefficients by factor name (e.g. ``ScreeningResult.coefficients``);
        names not among ``factors`` are ignored, factors without one do not move.
    factors : sequence of Factor
    n_steps : int
        Steps after the base point.
    step : float
        Coded step of the factor with the largest coefficient.
    direction : float
        +1 to increase the response, -1 to decrease it.
    base : mapping, optional
        Start in actual units; default the box centre.
    stay_in_box : bool
        Stop the path where it would leave the factor box.

    Returns
    -------
    DataFrame
        Columns ``step`` and the factors in actual units.
    """
    factors = check_factors(factors)
    b = np.array([float(coefficients.get(f.name, 0.0)) for f in factors])
    if not np.any(b != 0):
        raise InputError("steepest ascent needs at least one non-zero coefficient")
    if direction == 0:
        raise InputError("direction must be +1 or -1")
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"step must be a positive number, got {step!r}")
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise InputError(f"steps must be an integer >= 1, got {n_steps!r}")
    if not stay_in_box:   # inside the box the path ends within 2/step steps anyway
        check_memory(300.0 * n_steps * (len(factors) + 1), f"a path of {n_steps} steps",
                     hint="use fewer --steps")
    delta = np.sign(direction) * step * b / np.max(np.abs(b))
    x0 = np.zeros(len(factors)) if base is None else np.array(
        [float(f.to_coded(base[f.name])) for f in factors])
    rows = []
    for s in range(n_steps + 1):
        x = x0 + s * delta
        if stay_in_box and np.any(np.abs(x) > 1 + 1e-12):
            break
        rows.append({"step": s, **{f.name: float(f.to_actual(x[j])) for j, f in enumerate(factors)}})
    return pd.DataFrame(rows)
