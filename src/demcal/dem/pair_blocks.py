"""Blocks of the pair list: a race-free, deterministic parallel force accumulation.

The particles are cut into blocks of ``B`` consecutive indices; block b owns the pairs whose
first member i lies in it (a contiguous range of the CSR list, the list being i < j). A pair
whose second member j lies less than ``C`` blocks further on (j < (b + C) B) is *local*.
The blocks b, b + C, b + 2C, ... (one *colour*) then write to disjoint particles, so the
pair loop runs the C colours one after the other, each in parallel over its blocks, and
adds every pair's force and torques straight into the two particles' accumulators: no
atomics, no per-pair result rows and no gather through a reverse index. The rare other
pairs (*spill*) are added serially after the colours.

Every particle therefore receives its pairs in an order fixed by the pair list alone:
runs stay bit-identical whatever the thread count. How parallel a colour is depends on the
particle order: with cell ordering (:meth:`Simulation._sort_particles`) a sphere's
partners lie within about two cell slabs of it in index, so ``B`` is about a slab's
population and a 50,000-sphere packing has ~10 blocks per colour.
"""

from __future__ import annotations

import numba
import numpy as np

#: Colours of the block schedule (C): pairs may reach C - 1 blocks ahead. More colours
#: mean smaller blocks (more of them per colour) and one more parallel loop per step.
COLOURS = 3
#: At most this fraction of the pairs is left to the serial spill loop.
SPILL_FRACTION = 1e-3
#: Smallest block (particles): below it a block is not worth a parallel iteration.
MIN_BLOCK = 64
#: Histogram buckets for the span quantile.
_BUCKETS = 4096


@numba.njit(cache=True)
def plan_blocks(n, pi, pj, colours, spill_fraction):
    """Block size and spill pairs for the pair list ``(pi, pj)`` of ``n`` particles.

    ``B`` = the (1 - ``spill_fraction``) quantile of the spans j - i (from a histogram,
    rounded up to its bucket) over C - 1, at least :data:`MIN_BLOCK`: a pair of span at
    most (C - 1) B is local wherever i lies in its block. Returns ``(B, spill)``, ``spill``
    the indices of the pairs with j >= (i // B + C) B in list order.
    """
    p = pi.shape[0]
    if p == 0 or n <= MIN_BLOCK:
        return max(n, 1), np.empty(0, np.int64)
    width = max(1, (n + _BUCKETS - 1) // _BUCKETS)
    hist = np.zeros(_BUCKETS + 1, np.int64)
    for k in range(p):
        hist[min((pj[k] - pi[k]) // width, _BUCKETS)] += 1
    allowed = int(spill_fraction * p)
    above = p
    q = n
    for b in range(_BUCKETS + 1):
        above -= hist[b]
        if above <= allowed:
            q = (b + 1) * width         # every span in buckets 0..b is below this
            break
    block = max(MIN_BLOCK, (q + colours - 2) // (colours - 1))
    if block >= n:
        return n, np.empty(0, np.int64)
    return block, np.flatnonzero(pj >= (pi // block + colours) * block).astype(np.int64)
