"""Neighbour search: cell list with a skin; contact history carried across rebuilds.

Candidate particle pairs are those whose surfaces are closer than the JKR reach |δ_c| plus
a skin; the list is rebuilt when some particle has moved more than half the skin since the
last build (then no pair can have come into range unseen). The list is a *half* list (each
pair once, i < j) in CSR form ordered by i, with a second, reverse CSR index by j so that a
per-particle gather can find the pairs where the particle is the second member without
atomics. Particle–wall-element candidates (distance < r + |δ_c| + skin) are found at the
same rebuilds, as a CSR list per particle.

History (tangential spring and rolling spring, 6 floats per contact) of a pair that is
still a candidate after a rebuild is copied over; a pair that dropped out has, by
construction, been out of contact for at least the skin and has no history worth keeping.

All loops over particles run in parallel (numba ``prange``) in two passes (count, then
fill; the pair build keeps each particle's partners in a buffer between the two, so it
searches the cells once), so no thread ever writes where another does.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

from demcal.dem.walls import wall_distance

#: Number of history floats per contact: tangential spring ξ (3), rolling spring (3).
N_HISTORY = 6


@numba.njit(cache=True, inline="always")
def _carry_history(hist, pos, old_start, old_partner, old_hist, i, partner):
    """Copy into ``hist[pos]`` the history row of ``i``'s old contact with ``partner``.

    ``old_start`` (CSR by particle), ``old_partner`` (the other particle or the wall
    element) and ``old_hist`` are the previous build's list; a new contact's row is left
    as it is (zero).
    """
    for k in range(old_start[i], old_start[i + 1]):
        if old_partner[k] == partner:
            for h in range(old_hist.shape[1]):
                hist[pos, h] = old_hist[k, h]
            break


@numba.njit(cache=True)
def bin_particles(x, active, lo, cell_size, dims):
    """Counting sort of the active particles into cells.

    Returns ``(cell_of, cell_start, cell_items)``: the cell of every particle (-1 if
    inactive), the CSR start of every cell (ncell + 1) and the particle ids by cell.
    """
    n = x.shape[0]
    nx, ny, nz = dims[0], dims[1], dims[2]
    ncell = nx * ny * nz
    cell_of = np.full(n, -1, np.int64)
    counts = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        if not active[i]:
            continue
        cx = min(max(int((x[i, 0] - lo[0]) / cell_size), 0), nx - 1)
        cy = min(max(int((x[i, 1] - lo[1]) / cell_size), 0), ny - 1)
        cz = min(max(int((x[i, 2] - lo[2]) / cell_size), 0), nz - 1)
        c = (cz * ny + cy) * nx + cx
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    cell_start = counts.copy()
    items = np.empty(counts[ncell], np.int64)
    fill = counts[:ncell].copy()
    for i in range(n):
        c = cell_of[i]
        if c >= 0:
            items[fill[c]] = i
            fill[c] += 1
    return cell_of, cell_start, items


#: Partners per particle kept by the neighbour search's buffer before it searches that
#: particle again into a list of its own: a sphere has about 6 contacts and, with a skin
#: of a radius, at most about 10 more partners within reach; the half stencil finds about
#: half of them.
PAIR_BUFFER = 32


@numba.njit(cache=True, inline="always")
def _half_partners(p, x, radius, reach, cell_of, cell_start, items, rank, nx, ny, nz, buf,
                   row):
    """Partners of particle ``p`` within ``reach`` (surface gap) in its half stencil.

    The half stencil is p's own cell, where only particles after p in the cell's list
    count, and the 13 neighbouring cells that come after p's cell in the grid order: every
    pair of particles within one cell of each other is found exactly once, from one of
    its two members. Writes up to ``buf.shape[1]`` partners into ``buf[row]`` and returns
    how many there are (possibly more than it wrote).
    """
    c = cell_of[p]
    cx = c % nx
    cy = (c // nx) % ny
    cz = c // (nx * ny)
    xp0 = x[p, 0]
    xp1 = x[p, 1]
    xp2 = x[p, 2]
    rp = radius[p]
    cap = buf.shape[1]
    found = 0
    for dz in range(0, 2):
        zz = cz + dz
        if zz >= nz:
            continue
        for dy in range(-1 if dz > 0 else 0, 2):
            yy = cy + dy
            if yy < 0 or yy >= ny:
                continue
            for dx in range(-1 if (dz > 0 or dy > 0) else 0, 2):
                xx = cx + dx
                if xx < 0 or xx >= nx:
                    continue
                cc = (zz * ny + yy) * nx + xx
                first = cell_start[cc]
                if cc == c:
                    first = rank[p] + 1
                for q in range(first, cell_start[cc + 1]):
                    j = items[q]
                    d0 = x[j, 0] - xp0
                    d1 = x[j, 1] - xp1
                    d2 = x[j, 2] - xp2
                    cut = rp + radius[j] + reach
                    if d0 * d0 + d1 * d1 + d2 * d2 < cut * cut:
                        if found < cap:
                            buf[row, found] = j
                        found += 1
    return found


@numba.njit(cache=True, inline="always")
def _carry_pair(hist, pre, pos, old_start, old_j, old_hist, old_pre, i, j):
    """Copy the old list's history and per-pair constants of pair (i, j) into row ``pos``.

    A new pair keeps a zero history and NaN constants (for ``pair_prepare`` to fill).
    """
    for k in range(old_start[i], old_start[i + 1]):
        if old_j[k] == j:
            for h in range(old_hist.shape[1]):
                hist[pos, h] = old_hist[k, h]
            for h in range(old_pre.shape[1]):
                pre[pos, h] = old_pre[k, h]
            return
    for h in range(pre.shape[1]):
        pre[pos, h] = np.nan


@numba.njit(cache=True, parallel=True, error_model="numpy")
def build_pairs(x, radius, active, lo, cell_size, dims, reach,
                old_start, old_j, old_hist, old_pre):
    """Half list of candidate pairs (i < j, surface gap < ``reach``) and carried history.

    ``reach`` = largest |δ_c| + skin (m). ``old_start`` (N + 1), ``old_j``, ``old_hist``
    (P_old, N_HISTORY) and ``old_pre`` (P_old, C) are the previous list. Returns
    ``(start, pi, pj, hist, pre)``: the new list in CSR form by i, each pair's history and
    per-pair constants carried over, NaN constants for new pairs.

    Each particle searches its half stencil (:func:`_half_partners`, in parallel) into a
    buffer of :data:`PAIR_BUFFER` partners; a serial pass files every pair under its
    smaller index (a particle with more partners than the buffer holds is searched again
    there), and a parallel pass carries the history. The order within a particle's list
    is fixed by the particle order alone, whatever the thread count.
    """
    n = x.shape[0]
    cell_of, cell_start, items = bin_particles(x, active, lo, cell_size, dims)
    nx, ny, nz = dims[0], dims[1], dims[2]
    rank = np.empty(n, np.int64)
    for q in range(items.shape[0]):
        rank[items[q]] = q
    buf = np.empty((n, PAIR_BUFFER), np.int64)
    found = np.zeros(n, np.int64)
    for p in prange(n):
        if cell_of[p] >= 0:
            found[p] = _half_partners(p, x, radius, reach, cell_of, cell_start, items, rank,
                                      nx, ny, nz, buf, p)
    # file each pair under its smaller index (serial: rows are written by many searches);
    # sweep 0 counts the rows, sweep 1 fills them
    counts = np.zeros(n + 1, np.int64)
    pi = np.empty(0, np.int64)
    pj = np.empty(0, np.int64)
    fill = np.empty(0, np.int64)
    for sweep in range(2):
        if sweep == 1:
            for i in range(n):
                counts[i + 1] += counts[i]
            pi = np.empty(counts[n], np.int64)
            pj = np.empty(counts[n], np.int64)
            fill = counts[:n].copy()
        for p in range(n):
            m = found[p]
            row = buf[p]
            if m > PAIR_BUFFER:          # more than the buffer held: search it again
                wide = np.empty((1, m), np.int64)
                _half_partners(p, x, radius, reach, cell_of, cell_start, items, rank,
                               nx, ny, nz, wide, 0)
                row = wide[0]
            for q in range(m):
                i = min(p, row[q])
                if sweep == 0:
                    counts[i + 1] += 1
                else:
                    pi[fill[i]] = i
                    pj[fill[i]] = max(p, row[q])
                    fill[i] += 1
    n_pairs = counts[n]
    hist = np.zeros((n_pairs, old_hist.shape[1]), np.float64)
    pre = np.empty((n_pairs, old_pre.shape[1]), np.float64)
    for i in prange(n):
        for pos in range(counts[i], counts[i + 1]):
            _carry_pair(hist, pre, pos, old_start, old_j, old_hist, old_pre, i, pj[pos])
    return counts, pi, pj, hist, pre


#: A wall element whose bounds span more cells than this is tested by every particle
#: (through its bounding box) instead of being binned (:func:`bin_wall_elements`).
GLOBAL_WALL_CELLS = 512


@numba.njit(cache=True, error_model="numpy")
def bin_wall_elements(bounds, margin, lo, cell_size, dims):
    """Cell → wall elements whose bounds, grown by ``margin``, reach into the cell.

    Elements unbounded on some axis (planes), and elements whose grown bounds span more
    than :data:`GLOBAL_WALL_CELLS` cells (a funnel cone, a disc), go to a global list
    instead: every particle tests those through their bounding box, which is cheaper than
    binning one element into tens of thousands of cells at every rebuild. Returns
    ``(global_elems, cell_start (ncell + 1), cell_elems)``.
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    ncell = nx * ny * nz
    n_el = bounds.shape[0]
    lo_c = np.zeros((n_el, 3), np.int64)
    hi_c = np.full((n_el, 3), -1, np.int64)
    is_glob = np.zeros(n_el, np.bool_)
    for e in range(n_el):
        finite = True
        for k in range(6):
            if not np.isfinite(bounds[e, k]):
                finite = False
        if not finite:
            is_glob[e] = True
            continue
        empty = False
        span = 1
        for k in range(3):
            a = int(np.floor((bounds[e, k] - margin - lo[k]) / cell_size))
            b = int(np.floor((bounds[e, k + 3] + margin - lo[k]) / cell_size))
            a = max(a, 0)
            b = min(b, dims[k] - 1)
            if a > b:
                empty = True
            else:
                span *= b - a + 1
            lo_c[e, k] = a
            hi_c[e, k] = b
        if empty:          # nowhere near any particle
            hi_c[e, 0] = -1
        elif span > GLOBAL_WALL_CELLS:
            is_glob[e] = True
    n_glob = 0
    for e in range(n_el):
        if is_glob[e]:
            n_glob += 1
    glob = np.empty(n_glob, np.int64)
    counts = np.zeros(ncell + 1, np.int64)
    g = 0
    for sweep in range(2):
        if sweep == 1:
            for c in range(ncell):
                counts[c + 1] += counts[c]
            items = np.empty(counts[ncell], np.int64)
            fill = counts[:ncell].copy()
        else:
            items = np.empty(0, np.int64)
            fill = np.empty(0, np.int64)
        for e in range(n_el):
            if is_glob[e]:
                if sweep == 0:
                    glob[g] = e
                    g += 1
                continue
            if hi_c[e, 0] < lo_c[e, 0]:
                continue
            for cz in range(lo_c[e, 2], hi_c[e, 2] + 1):
                for cy in range(lo_c[e, 1], hi_c[e, 1] + 1):
                    for cx in range(lo_c[e, 0], hi_c[e, 0] + 1):
                        c = (cz * ny + cy) * nx + cx
                        if sweep == 0:
                            counts[c + 1] += 1
                        else:
                            items[fill[c]] = e
                            fill[c] += 1
    return glob, counts, items


@numba.njit(cache=True, inline="always")
def _wall_candidate(x, i, r, lim, e, kind, params, bounds):
    """Is element ``e`` within ``lim`` of particle ``i``'s centre (bounding box first)?"""
    if (x[i, 0] < bounds[e, 0] - lim or x[i, 0] > bounds[e, 3] + lim
            or x[i, 1] < bounds[e, 1] - lim or x[i, 1] > bounds[e, 4] + lim
            or x[i, 2] < bounds[e, 2] - lim or x[i, 2] > bounds[e, 5] + lim):
        return False
    dist, _, _, _ = wall_distance(kind[e], params[e], x[i, 0], x[i, 1], x[i, 2])
    return dist < lim and dist > -r


#: Wall-element candidates per particle the wall search keeps between its two sweeps.
WALL_BUFFER = 8


@numba.njit(cache=True, parallel=True, error_model="numpy")
def build_wall_pairs(x, radius, active, kind, params, bounds, reach,
                     old_start, old_e, old_hist, lo, cell_size, dims):
    """Particle–wall-element candidates (distance < r + ``reach``), CSR by particle.

    Elements are binned into the particle cell grid (``lo``, ``cell_size``, ``dims``, which
    must cover every active particle), so each particle tests only the elements near its
    cell plus the unbounded ones (planes): the cost does not grow with the size of a mesh.
    A plane's signed distance counts too: a particle behind a plane but within its own
    radius of it (tunnelled through) is kept as a candidate, to be pushed back.
    Returns ``(start, elem, hist)``; each particle's elements in increasing order.
    """
    n = x.shape[0]
    r_max = 0.0
    for i in range(n):
        if active[i]:
            r_max = max(r_max, radius[i])
    glob, cstart, citems = bin_wall_elements(bounds, r_max + reach, lo, cell_size, dims)
    nx, ny, nz = dims[0], dims[1], dims[2]
    counts = np.zeros(n + 1, np.int64)
    # the first sweep keeps up to WALL_BUFFER candidates per particle, so the second copies
    # them instead of testing every element again
    buf = np.empty((n, WALL_BUFFER), np.int64)
    for sweep in range(2):
        if sweep == 1:
            for i in range(n):
                counts[i + 1] += counts[i]
            elem = np.empty(counts[n], np.int64)
            hist = np.zeros((counts[n], old_hist.shape[1]), np.float64)
        else:
            elem = np.empty(0, np.int64)
            hist = np.zeros((0, old_hist.shape[1]), np.float64)
        for i in prange(n):
            if not active[i]:
                continue
            if sweep == 1 and counts[i + 1] - counts[i] <= WALL_BUFFER:
                for q in range(counts[i + 1] - counts[i]):
                    elem[counts[i] + q] = buf[i, q]
                    _carry_history(hist, counts[i] + q, old_start, old_e, old_hist, i,
                                   buf[i, q])
                continue
            r = radius[i]
            lim = r + reach
            cx = min(max(int((x[i, 0] - lo[0]) / cell_size), 0), nx - 1)
            cy = min(max(int((x[i, 1] - lo[1]) / cell_size), 0), ny - 1)
            cz = min(max(int((x[i, 2] - lo[2]) / cell_size), 0), nz - 1)
            c = (cz * ny + cy) * nx + cx
            found = 0
            pos = counts[i] if sweep == 1 else 0
            # merge the two increasing lists (global, this cell's) so the order is by element
            a = 0
            b = cstart[c]
            b_end = cstart[c + 1]
            while a < glob.shape[0] or b < b_end:
                if b >= b_end or (a < glob.shape[0] and glob[a] < citems[b]):
                    e = glob[a]
                    a += 1
                else:
                    e = citems[b]
                    b += 1
                if not _wall_candidate(x, i, r, lim, e, kind, params, bounds):
                    continue
                if sweep == 0:
                    if found < WALL_BUFFER:
                        buf[i, found] = e
                    found += 1
                else:
                    elem[pos] = e
                    _carry_history(hist, pos, old_start, old_e, old_hist, i, e)
                    pos += 1
            if sweep == 0:
                counts[i + 1] = found
    return counts, elem, hist


@numba.njit(cache=True)
def active_bounds(x, active):
    """``(lo (3), hi (3), count)``: bounding box of the active particles' centres."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    count = 0
    for i in range(x.shape[0]):
        if active[i]:
            count += 1
            for k in range(3):
                lo[k] = min(lo[k], x[i, k])
                hi[k] = max(hi[k], x[i, k])
    return lo, hi, count


#: The cell grid may hold this many cells whatever the particle count: a pour spreads few
#: particles over a tall, mostly empty box (funnel, falling stream, heap), and a grid
#: capped at a few cells per particle then has cells several cut-offs wide, each holding
#: tens of candidates (the neighbour build was most of a pour's time). 2^20 cells cost
#: 8 MB and about a millisecond per rebuild to bin.
MIN_GRID_CELLS = 1 << 20


def grid_for(x: np.ndarray, active: np.ndarray, cell_min: float, max_cells: int):
    """Cell grid over the active particles' bounding box: ``(lo, cell_size, dims)``.

    The cell is at least ``cell_min`` (the largest pair cut-off) and grown so that the
    grid has at most ``max(max_cells, MIN_GRID_CELLS)`` cells (particles scattered far
    apart). The cells are counted in floating point: particles a kilometre apart with a
    sub-millimetre cut-off give more than 2^63 cells on the first try, which an integer
    product would wrap to a negative count (issue 26).
    """
    lo, hi, count = active_bounds(x, active)
    if count == 0:
        return np.zeros(3), float(cell_min), np.ones(3, np.int64)
    span = np.maximum(hi - lo, 0.0)
    size = float(cell_min)
    cap = max(int(max_cells), MIN_GRID_CELLS)
    while True:
        cells = np.maximum(np.floor(span / size) + 1.0, 1.0)   # exact integers below 2^53
        if float(np.prod(cells)) <= cap:
            break
        size *= 1.26
    dims = cells.astype(np.int64)
    return lo.astype(np.float64), size, dims.astype(np.int64)
