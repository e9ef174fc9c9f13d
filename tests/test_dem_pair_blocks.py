"""The pair loop's block schedule (demcal.dem.pair_blocks): race-free and schedule-blind."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from demcal.dem.pair_blocks import COLOURS, MIN_BLOCK, plan_blocks

from demcal.dem.simulation import ParticleSet, Simulation
from test_dem_simulation import RUBBER, STEEL, R, box_walls, lattice, pairs


def _pair_list(n, p, rng, far=0.0):
    """A random i < j CSR-sorted pair list of mostly short spans (a fraction ``far`` long)."""
    i = rng.integers(0, n - 1, p)
    span = np.where(rng.random(p) < far, rng.integers(1, n, p), rng.integers(1, 300, p))
    j = np.minimum(i + span, n - 1)
    keep = j > i
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    return i[order], j[order]


def _check_plan(n, pi, pj, colours, fraction):
    block, spill = plan_blocks(n, pi, pj, colours, fraction)
    assert block >= 1
    local = pj < (pi // block + colours) * block
    np.testing.assert_array_equal(np.flatnonzero(~local), spill)
    assert len(spill) <= fraction * len(pi)
    # race freedom: within a colour no particle is touched by the local pairs of two blocks
    b_of = pi // block
    for c in range(colours):
        sel = local & (b_of % colours == c)
        touched = np.concatenate([pi[sel], pj[sel]])
        owner = np.concatenate([b_of[sel], b_of[sel]])
        first = {}
        for t, o in zip(touched.tolist(), owner.tolist()):
            assert first.setdefault(t, o) == o, f"particle {t} written by blocks {first[t]}, {o}"
    return block, spill


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 5000), p=st.integers(0, 3000), seed=st.integers(0, 2**31),
       far=st.sampled_from([0.0, 0.01, 0.3]), colours=st.integers(2, 5),
       fraction=st.sampled_from([0.0, 1e-3, 0.1]))
def test_every_pair_is_local_to_a_colour_or_spilled(n, p, seed, far, colours, fraction):
    pi, pj = _pair_list(n, p, np.random.default_rng(seed), far)
    _check_plan(n, pi, pj, colours, fraction)


def test_block_size_follows_the_spans():
    n = 100_000
    pi, pj = _pair_list(n, 200_000, np.random.default_rng(1))
    block, spill = _check_plan(n, pi, pj, COLOURS, 1e-3)
    assert len(spill) == 0                     # no long spans: nothing left to the serial loop
    assert max(MIN_BLOCK, 299 // (COLOURS - 1)) <= block <= 300 // (COLOURS - 1) + 30
    pi, pj = _pair_list(n, 200_000, np.random.default_rng(2), far=0.01)
    block, spill = _check_plan(n, pi, pj, COLOURS, 1e-2)
    assert 0 < len(spill) <= 2000 and block < 1000   # the 1 % far pairs are spilled


def _pair_sums(sim, block, spill):
    """The per-particle pair sums of one force evaluation under a given schedule."""
    acc = np.zeros_like(sim._pacc)
    out = np.zeros((0, sim._pout.shape[1]))
    sim._kernels.pair_forces(sim._x, sim._v, sim._w, sim._radius, sim._mass, sim._mat,
                             sim._table, sim._start, sim._pi, sim._pj, block, COLOURS,
                             spill, sim._pre, sim._hist.copy(), acc, out, sim._models, 0.0,
                             sim._asleep, sim._wake, False, 0.0)
    return acc


def test_pair_sums_do_not_depend_on_the_schedule():
    """Serial (one block), as planned, and blocks of one or two spheres (most pairs then go
    to the serial spill loop): the same sums."""
    pos, vel = lattice(12, 2.05 * R, R + 2e-4, seed=5, speed=0.3, jitter=2e-4)
    sim = Simulation([RUBBER, STEEL], pairs(0.4, 0.5, 0.1, 0.5, 0.2),
                     ParticleSet(pos, np.full(len(pos), R), "rubber", velocity=vel),
                     box_walls(0.07), rolling_model="C", cell_order=True)
    sim.run(100 * sim.dt)
    n = sim._x.shape[0]
    assert len(sim._pi) > 1000
    serial = _pair_sums(sim, n, np.zeros(0, np.int64))
    scale = np.abs(serial).max(axis=0)
    assert np.all(scale[:6] > 0)
    for block in (sim._block, 2, 1):
        spill = np.flatnonzero(sim._pj >= (sim._pi // block + COLOURS) * block)
        if block == sim._block:
            np.testing.assert_array_equal(spill, sim._spill)
        else:
            assert len(spill) > len(sim._pi) // 2
        got = _pair_sums(sim, block, spill)
        np.testing.assert_allclose(got, serial, rtol=0, atol=1e-12 * scale.max())
