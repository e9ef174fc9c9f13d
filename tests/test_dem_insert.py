"""Simulation.insert: spheres added during a run leave everything else as it was."""

import math

import numpy as np
import pytest

from demcal.dem.materials import InteractionPair, Material
from demcal.dem.simulation import ParticleSet, Simulation
from demcal.dem.walls import PlaneWall
from demcal.errors import InputError

RUBBER = Material("rubber", density=2000.0, shear_modulus=1.0e7, poisson=0.3)
STEEL = Material("steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)
R = 2e-3
#: gravity with a tangential part: the upper sphere leans on the fixed one (tan = 0.2)
TILTED_G = (1.962, 0.0, -9.81)


def sticking_pair(**kw):
    """Sphere 1 rests on the fixed sphere 0 under tilted gravity; friction and rolling
    resistance hold it, so the tangential spring stays loaded (sticking, not sliding)."""
    ps = ParticleSet([[0, 0, 0], [0, 0, 2 * R]], [R, R], "rubber", fixed=[True, False])
    pairs = [InteractionPair(("rubber", "rubber"), 0.3, 1.0, 1.0, 0.05),
             InteractionPair(("rubber", "steel"), 0.3, 0.5, 0.1, 0.0)]
    return Simulation([RUBBER, STEEL], pairs, ps, gravity=TILTED_G,
                      domain_min=(-0.1, -0.1, -0.005), domain_max=(0.2, 0.1, 0.1), **kw)


def rain(sim, rng, k=20):
    """Insert ``k`` spheres in free flight far from the pair (x around 0.1 m)."""
    pos = np.column_stack([rng.uniform(0.08, 0.12, k), rng.uniform(-0.02, 0.02, k),
                           rng.uniform(0.0, 0.08, k)])
    return sim.insert(pos, rng.uniform(0.9 * R, 1.1 * R, k), "rubber", on_overlap="skip",
                      velocity=(0.0, 0.0, -3.0))


def test_sticking_contact_is_bit_identical_with_insertions_elsewhere():
    alone, busy = sticking_pair(), sticking_pair()
    rng = np.random.default_rng(4)
    n_runs = 12
    for seg in range(1, n_runs + 1):
        t = seg * 150 * alone.dt
        alone.run(t)
        busy.run(t)
        if seg < n_runs:
            rain(busy, rng)
    assert busy.n_ids > 150 and busy.n_removed > 0          # grew, and spheres left the box
    assert busy._x.shape[0] < 2 * busy.n_ids                 # geometric room, not per call
    pair_a = alone._hist[(alone._pi == 0) & (alone._pj == 1)]
    pair_b = busy._hist[(busy._ids[busy._pi] == 0) & (busy._ids[busy._pj] == 1)]
    assert np.linalg.norm(pair_a[0, :3]) > 1e-7             # the tangential spring is loaded
    np.testing.assert_array_equal(pair_a, pair_b)
    for name in ("positions", "velocities", "angular_velocities"):
        np.testing.assert_array_equal(getattr(alone, name), getattr(busy, name)[:2],
                                      err_msg=name)
    # it sticks: the upper sphere hardly moves in 1800 steps
    assert np.linalg.norm(alone.velocities[1]) < 1e-3


def test_one_rebuild_per_insertion_and_geometric_growth():
    sim = sticking_pair()
    caps = set()
    for i in range(60):
        before = sim.n_rebuilds
        ids = sim.insert([0.05 + 2.5 * R * (i % 10), 0.0, 0.01 + 2.5 * R * (i // 10)], R, "rubber")
        assert sim.n_rebuilds == before + 1
        assert ids.tolist() == [2 + i]
        caps.add(sim._x.shape[0])
    assert sim.n_ids == 62 and len(caps) <= math.ceil(math.log(62 / 2) / math.log(1.5)) + 1
    assert sim.positions.shape == (62, 3) and sim.active.shape == (62,)
    np.testing.assert_allclose(sim.positions[2:, 1], 0.0)


def test_overlap_is_an_error_or_skipped():
    sim = sticking_pair()
    with pytest.raises(InputError, match="particles 1 and 2 are at the same position") as exc:
        sim.insert([0, 0, 2 * R], R, "rubber")
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError, match="particles 1 and 2 overlap by 25 %"):
        sim.insert([1.75 * R, 0, 2 * R], R, "rubber")
    with pytest.raises(InputError, match="outside the domain box"):
        sim.insert([0.5, 0, 0], R, "rubber")
    assert sim.n_ids == 2                                    # nothing went in
    ids = sim.insert([[0, 0, 2 * R], [0.05, 0, 0], [0.05 + R, 0, 0], [0.05, 0, 0.03]], R,
                     "rubber", on_overlap="skip")
    assert ids.tolist() == [-1, 2, -1, 3]                     # the later of a pair gives way
    assert sim.n_ids == 4


def test_insert_checks_walls_materials_and_time_step():
    ps = ParticleSet([[0, 0, 0.01]], [R], "rubber")
    sim = Simulation([RUBBER, STEEL], [InteractionPair(("rubber", "rubber"), 0.5, 0.5, 0.1),
                                       InteractionPair(("rubber", "steel"), 0.5, 0.5, 0.1)],
                     ps, [PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="steel")])
    with pytest.raises(InputError, match="particle 1 is behind plane wall 0"):
        sim.insert([0.01, 0, -R / 2], R, "rubber")
    with pytest.raises(InputError, match="particle 1 overlaps wall 0 .plane. by 50 %"):
        sim.insert([0.01, 0, R / 2], R, "rubber")
    with pytest.raises(InputError, match="Rayleigh time step"):
        sim.insert([0.01, 0, 0.01], R / 50, "rubber")
    with pytest.raises(InputError, match="unknown material"):
        sim.insert([0.01, 0, 0.01], R, "clay")
    assert sim.insert([0.01, 0, R], R, "rubber").tolist() == [1]   # touching is fine


@pytest.mark.parametrize("cell_order", [False, True])
def test_checkpoint_across_insertions_continues_bit_identically(tmp_path, cell_order):
    sim = sticking_pair(cell_order=cell_order)
    rng = np.random.default_rng(9)
    sim.run(100 * sim.dt)
    rain(sim, rng)
    sim.run(200 * sim.dt)
    sim.save_checkpoint(tmp_path / "c.npz")
    back = Simulation.load_checkpoint(tmp_path / "c.npz")
    assert back.n_ids == sim.n_ids
    for s, r in ((sim, np.random.default_rng(11)), (back, np.random.default_rng(11))):
        rain(s, r)
        s.run(400 * s.dt)
        rain(s, r)
        s.run(600 * s.dt)
    for name in ("positions", "velocities", "angular_velocities", "radii", "active"):
        np.testing.assert_array_equal(getattr(sim, name), getattr(back, name), err_msg=name)
    np.testing.assert_array_equal(sim._hist, back._hist)


@pytest.mark.parametrize("pos, radius, message", [
    ([[0, 0, 0.01], [0, 0, 0.01]], [R, R], "particles 0 and 1 are at the same position"),
    ([[0, 0, 0.01], [0, 0, 0.01 + 1.75 * R]], [R, R], "particles 0 and 1 overlap by 25 %"),
    ([[0, 0, 0.01], [0.5, 0, 0.01]], [R, R], "particle 1 at .* is outside the domain box"),
    ([[0, 0, 0.01], [0.02, 0, -0.03]], [R, R], "particle 1 is behind plane wall 0"),
])
def test_bad_start_is_an_error_naming_the_particle(pos, radius, message):
    with pytest.raises(InputError, match=message) as exc:
        Simulation([RUBBER, STEEL], [InteractionPair(("rubber", "rubber"), 0.5, 0.5, 0.1),
                                     InteractionPair(("rubber", "steel"), 0.5, 0.5, 0.1)],
                   ParticleSet(pos, radius, "rubber"),
                   [PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="steel")],
                   domain_min=(-0.1, -0.1, -0.1), domain_max=(0.1, 0.1, 0.1))
    assert "\n" not in str(exc.value)
