"""Simulation: energy conservation, neighbour lists, checkpoints, guards, removal, outputs."""

import itertools
import json
import math

import numpy as np
import pytest

from demcal.dem.materials import InteractionPair, Material
from demcal.dem.simulation import ParticleSet, Simulation
from demcal.dem.walls import PlaneWall
from demcal.errors import InputError, SimulationError

RUBBER = Material("rubber", density=2000.0, shear_modulus=1.0e7, poisson=0.3)
STEEL = Material("steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)
R = 5e-3


def box_walls(half=0.03):
    return [PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="steel"),
            PlaneWall(point=(-half, 0, 0), normal=(1, 0, 0), material="steel"),
            PlaneWall(point=(half, 0, 0), normal=(-1, 0, 0), material="steel"),
            PlaneWall(point=(0, -half, 0), normal=(0, 1, 0), material="steel"),
            PlaneWall(point=(0, half, 0), normal=(0, -1, 0), material="steel")]


def lattice(n_side, spacing, z0, seed, speed, jitter=0.0):
    rng = np.random.default_rng(seed)
    c = (np.arange(n_side) - (n_side - 1) / 2) * spacing
    pos = np.array([(x, y, z0 + k * spacing) for k in range(n_side) for y in c for x in c])
    pos += rng.uniform(-jitter, jitter, pos.shape)
    vel = rng.normal(0, speed, pos.shape)
    return pos, vel


def pairs(e, mu_s, mu_r, gamma, gamma_wall=None):
    return [InteractionPair(("rubber", "rubber"), e, mu_s, mu_r, gamma),
            InteractionPair(("rubber", "steel"), e, mu_s, mu_r,
                            gamma if gamma_wall is None else gamma_wall)]


def e_star(a, b):
    ea = 2 * a.shear_modulus * (1 + a.poisson)
    eb = 2 * b.shear_modulus * (1 + b.poisson)
    return 1 / ((1 - a.poisson**2) / ea + (1 - b.poisson**2) / eb)


def total_energy(sim, walls):
    """Kinetic + gravitational (above z = 0) + Hertz elastic energy (8/15) E* √R* δ^{5/2}."""
    x, r, m = sim._x, sim._radius, sim._mass
    energy = sim.kinetic_energy() + float(np.sum(m * 9.81 * x[:, 2]))
    e_pp, e_pw = e_star(RUBBER, RUBBER), e_star(RUBBER, STEEL)
    for i, j in itertools.combinations(range(len(x)), 2):
        d = r[i] + r[j] - np.linalg.norm(x[i] - x[j])
        if d > 0:
            energy += 8 / 15 * e_pp * math.sqrt(r[i] * r[j] / (r[i] + r[j])) * d**2.5
    for w in walls:
        d = r - (x - w.point) @ w.normal
        d = d[d > 0]
        energy += float(np.sum(8 / 15 * e_pw * np.sqrt(r[0]) * d**2.5))
    return energy


def test_energy_conserved_without_damping_and_friction():
    walls = box_walls()
    pos, vel = lattice(3, 2.2 * R, R + 1e-4, seed=1, speed=0.5)
    sim = Simulation([RUBBER, STEEL], pairs(1.0, 0.0, 0.0, 0.0),
                     ParticleSet(pos, np.full(len(pos), R), "rubber", velocity=vel), walls,
                     dt_rayleigh_fraction=0.02)
    sim.record_pair_forces = True      # to count the samples with pair contacts
    e0 = total_energy(sim, walls)
    worst = 0.0
    contacts = 0
    for k in range(1, 101):
        sim.run(k * 100 * sim.dt)
        worst = max(worst, abs(total_energy(sim, walls) - e0) / e0)
        contacts += int(np.any(sim._pf != 0))
    assert sim.step_count == 10_000
    assert contacts > 10          # it really is a bouncing packing
    print("worst energy error", worst, "samples with contacts", contacts)
    assert worst < 1e-4


def _dense_sim(seed=3, rolling_model="A", cell_order=False, shuffle=False):
    pos, vel = lattice(4, 2.05 * R, R + 2e-4, seed=seed, speed=0.3, jitter=2e-4)
    if shuffle:
        perm = np.random.default_rng(seed).permutation(len(pos))
        pos, vel = pos[perm], vel[perm]
    return Simulation([RUBBER, STEEL], pairs(0.4, 0.5, 0.1, 0.5, 0.2),
                      ParticleSet(pos, np.full(len(pos), R), "rubber", velocity=vel),
                      box_walls(0.025), rolling_model=rolling_model, cell_order=cell_order)


def test_neighbour_list_with_more_partners_than_the_search_buffer():
    # a skin of 5 radii gives the inner spheres of a close lattice (over 130 partners,
    # half of them in the half stencil) more partners than the neighbour search's
    # per-particle buffer holds (neighbors.PAIR_BUFFER): those are searched again, and the
    # list is still exactly the brute-force one
    from demcal.dem.neighbors import PAIR_BUFFER

    pos, vel = lattice(6, 2.05 * R, R + 2e-4, seed=1, speed=0.0, jitter=2e-4)
    sim = Simulation([RUBBER, STEEL], pairs(0.4, 0.5, 0.1, 0.0),
                     ParticleSet(pos, np.full(len(pos), R), "rubber"), box_walls(0.05),
                     skin=5.0 * R)
    x, r = sim._x, sim._radius
    want = {(i, j) for i, j in itertools.combinations(range(len(x)), 2)
            if np.linalg.norm(x[i] - x[j]) < r[i] + r[j] + sim._reach}
    got = list(zip(sim._pi.tolist(), sim._pj.tolist()))
    assert len(got) == len(set(got)) and set(got) == want
    assert all(i < j for i, j in got)
    assert np.bincount(np.concatenate([sim._pi, sim._pj])).max() > 4 * PAIR_BUFFER


def test_neighbour_list_matches_brute_force_and_keeps_history():
    sim = _dense_sim()
    sim.run(300 * sim.dt)
    x, r = sim._x, sim._radius
    want = {(i, j) for i, j in itertools.combinations(range(len(x)), 2)
            if np.linalg.norm(x[i] - x[j]) < r[i] + r[j] + sim._reach}
    got = set(zip(sim._pi.tolist(), sim._pj.tolist()))
    assert want <= got                     # every pair within reach is a candidate
    # and the list holds no pair that was beyond reach + skin at the last build
    held = {(i, j): sim._hist[k].copy() for k, (i, j) in enumerate(zip(sim._pi, sim._pj))
            if np.any(sim._hist[k] != 0)}
    assert len(held) > 10
    sim._rebuild()
    after = {(i, j): sim._hist[k] for k, (i, j) in enumerate(zip(sim._pi, sim._pj))}
    for key, h in held.items():
        np.testing.assert_array_equal(after[key], h)
    wall_held = sim._whist[np.any(sim._whist != 0, axis=1)]
    assert len(wall_held) > 0


@pytest.mark.parametrize("model, cell_order", [("A", False), ("C", False), ("A", True)])
def test_checkpoint_gives_identical_continuation(tmp_path, model, cell_order):
    straight = _dense_sim(rolling_model=model, cell_order=cell_order, shuffle=cell_order)
    n1, n2 = 700, 1400
    straight.run(n2 * straight.dt)
    first = _dense_sim(rolling_model=model, cell_order=cell_order, shuffle=cell_order)
    first.run(n1 * first.dt)
    first.save_checkpoint(tmp_path / "c.npz")
    resumed = Simulation.load_checkpoint(tmp_path / "c.npz")
    resumed.run(n2 * resumed.dt)
    assert resumed.step_count == straight.step_count == n2
    assert straight.n_rebuilds > 2
    for name in ("_x", "_v", "_w", "_acc", "_alpha", "_hist", "_whist"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(straight, name), err_msg=name)
    assert resumed.time == straight.time


def test_cell_order_changes_nothing_but_the_memory_layout():
    """Sorting the particles by cell (and re-sorting) gives the same motion, in original order."""
    import demcal.dem.stepping as stepping   # the rebuild reads SORT_EVERY there

    plain = _dense_sim(shuffle=True)
    old = stepping.SORT_EVERY
    stepping.SORT_EVERY = 2            # re-sort often, with contact history to carry
    try:
        ordered = _dense_sim(shuffle=True, cell_order=True)
        plain.run(600 * plain.dt)
        ordered.run(600 * ordered.dt)
    finally:
        stepping.SORT_EVERY = old
    assert ordered.n_rebuilds > 4
    assert not np.array_equal(ordered._ids, np.arange(len(ordered._ids)))
    # same physics up to the summation order of the contact forces (round-off)
    np.testing.assert_allclose(ordered.positions, plain.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ordered.velocities, plain.velocities, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ordered.angular_velocities, plain.angular_velocities, rtol=0, atol=1e-3)


def test_nan_guard_names_cause_and_keeps_checkpoint(tmp_path):
    sim = _dense_sim()
    sim.run(200 * sim.dt, out_dir=tmp_path, checkpoint_every=100 * sim.dt, vtu=False)
    ckpt = tmp_path / "checkpoint.npz"
    saved_step = Simulation.load_checkpoint(ckpt).step_count
    sim._v[5] = np.nan
    with pytest.raises(SimulationError, match=r"time step .* too large .*checkpoint.npz"):
        sim.run(400 * sim.dt)
    assert Simulation.load_checkpoint(ckpt).step_count == saved_step == 200


def test_runaway_guard():
    sim = _dense_sim()
    sim._v[0] = (1e4, 0, 0)
    with pytest.raises(SimulationError, match="m/s"):
        sim.run(10 * sim.dt)


def test_particles_leaving_domain_are_removed_and_counted(tmp_path):
    pos = [[0, 0, 0.05], [0.02, 0, 0.05], [-0.02, 0, 0.05]]
    vel = [[0, 0, 0], [2.0, 0, 0], [0, 0, 0]]
    sim = Simulation([RUBBER], [InteractionPair(("rubber", "rubber"), 0.5, 0.5, 0.0)],
                     ParticleSet(pos, [R] * 3, "rubber", velocity=vel), gravity=(0, 0, 0),
                     domain_min=(-0.1, -0.1, -0.1), domain_max=(0.1, 0.1, 0.1))
    res = sim.run(0.1, out_dir=tmp_path, output_every=0.01)
    assert res.n_removed == sim.n_removed == 1
    assert res.n_particles == sim.n_particles == 2
    assert sim.positions.shape == (2, 3)
    traj = np.load(tmp_path / "trajectory.npz")
    assert traj["x"].shape == (11, 3, 3)
    assert np.all(np.isnan(traj["x"][-1, 1])) and np.all(np.isfinite(traj["x"][-1, [0, 2]]))
    # removed when crossing x = 0.1: at t = (0.1 - 0.02)/2 = 0.04 s
    assert np.isfinite(traj["x"][3, 1, 0]) and np.isnan(traj["x"][5, 1, 0])
    info = json.loads((tmp_path / "result.json").read_text())
    assert info["n_removed"] == 1 and info["stopped_because"] == "t_end"
    assert (tmp_path / "vtk").is_dir()


def test_stop_when_and_progress_bar(capsys):
    sim = _dense_sim()
    res = sim.run(1.0, progress=True, check_every=50 * sim.dt,
                  stop_when=lambda s: s.step_count >= 200)
    assert res.stopped_because == "stop_when" and res.steps == 200
    assert "particles" in capsys.readouterr().out


def test_time_step_from_rayleigh_fraction():
    sim = _dense_sim()
    t_r = math.pi * R * math.sqrt(2000.0 / 1e7) / (0.1631 * 0.3 + 0.8766)
    assert sim.rayleigh_time_step == pytest.approx(t_r, rel=1e-12)
    assert sim.dt == pytest.approx(0.1 * t_r, rel=1e-12)


def _simple(**kw):
    args = dict(materials=[RUBBER, STEEL], interactions=pairs(0.5, 0.5, 0.1, 0.0),
                particles=ParticleSet([[0, 0, 0.01], [0, 0, 0.03]], [R, R], "rubber"),
                walls=box_walls())
    args.update(kw)
    return Simulation(**args)


@pytest.mark.parametrize("kwargs, message", [
    (dict(dt=1e-3), "above the Rayleigh time step"),
    (dict(interactions=pairs(0.5, 0.5, 0.1, 0.0)[:1]), "missing interaction pair"),
    (dict(particles=ParticleSet([[0, 0, 0.01]], [-R], "rubber")), "radius must be positive"),
    (dict(particles=ParticleSet([[0, 0, 0.01], [0, 0, 0.01 + 1.98 * R]], [R, R], "rubber",
                               fixed=[True, True])),
     "fixed particles 0 and 1 overlap"),
    (dict(particles=ParticleSet([[0, 0, 0.01]], [R], "clay")), "unknown material"),
    (dict(rolling_model="B"), "rolling_model"),
    (dict(interactions=pairs(0.5, 0.5, 0.1, 0.0) * 2), "given twice"),
])
def test_bad_input_is_one_line_input_error(kwargs, message):
    with pytest.raises(InputError, match=message) as exc:
        _simple(**kwargs)
    assert "\n" not in str(exc.value)


def test_contact_time_warning():
    with pytest.warns(UserWarning, match="fewer than 10 steps per Hertz contact"):
        _simple(particles=ParticleSet([[0, 0, 0.01]], [R], "rubber", velocity=[[0, 0, -50.0]]),
                dt_rayleigh_fraction=0.9)


def test_results_do_not_depend_on_thread_count():
    """Race-free kernels: one thread and two threads give bit-identical runs."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    one, two = _dense_sim(), _dense_sim()
    one.run(300 * one.dt, threads=1)
    two.run(300 * two.dt, threads=2)
    for name in ("_x", "_v", "_w", "_hist", "_whist"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=name)


def test_wall_candidates_match_brute_force_with_a_mesh():
    """Binning wall elements into cells finds exactly the brute-force candidates."""
    from demcal.dem.walls import DiscWall, MeshWall, wall_distance

    # a closed cube of 12 triangles around the particles, subdivided faces make it finer
    h = 0.025
    v = np.array([[x, y, z] for z in (0, 2 * h) for y in (-h, h) for x in (-h, h)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    walls = [MeshWall(v, np.array(faces), "steel"),
             DiscWall(center=(0, 0, 0.01), normal=(0, 0, 1), radius=0.008, material="steel"),
             PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="steel")]
    pos, vel = lattice(4, 2.4 * R, R + 2e-4, seed=5, speed=0.5, jitter=1e-3)
    pos = pos[np.abs(pos[:, 2] - 0.01) > R + 1e-3]          # none starting inside the disc
    sim = Simulation([RUBBER, STEEL], pairs(0.4, 0.5, 0.1, 0.5, 0.2),
                     ParticleSet(pos, np.full(len(pos), R), "rubber", velocity=vel[:len(pos)]),
                     walls)
    sim.run(300 * sim.dt)
    wa = sim._wa
    got = {(i, int(e)) for i in range(len(pos))
           for e in sim._welem[sim._wstart[i]:sim._wstart[i + 1]]}
    want = set()
    for i in range(len(pos)):
        for e in range(len(wa.kind)):
            d = wall_distance(wa.kind[e], wa.params[e], *sim._x_ref[i])[0]
            if -R < d < R + sim._reach:
                want.add((i, e))
    assert got == want
    assert len({e for _, e in got}) > 5      # several triangles, the disc and the plane


def test_blow_up_of_a_deeply_overlapping_start_is_caught():
    """No injected NaN: a 50 % overlap at dt = T_R throws a particle beyond the speed limit
    (the start check is switched off here to reach the guard)."""
    ps = ParticleSet([[0, 0, 0], [R, 0, 0]], [R, R], "rubber")
    sim = Simulation([RUBBER], [InteractionPair(("rubber", "rubber"), 0.9, 0.5, 0.1)], ps,
                     dt_rayleigh_fraction=1.0, gravity=(0, 0, 0), overlap_tolerance=math.inf)
    with pytest.raises(SimulationError, match="too large for the shear modulus"):
        sim.run(100 * sim.dt)


def test_nan_guard_also_in_the_fused_step():
    """The drift fused into the force loop reports a NaN as the separate drift does."""
    sim = _dense_sim()
    sim.run(50 * sim.dt)
    sim._step(fuse_next=True)
    sim._w[7] = np.nan                      # appears during the fused kick and drift
    sim._step(fuse_next=True)
    assert sim._pending is not None and sim._pending[2] >= 1
    with pytest.raises(SimulationError, match="non-finite"):
        sim._step(fuse_next=True)


def test_outputs_do_not_change_the_run(tmp_path):
    """Observed (unfused) and unobserved (fused) steps give bit-identical states."""
    quiet, watched = _dense_sim(), _dense_sim()
    quiet.run(400 * quiet.dt)
    watched.run(400 * watched.dt, out_dir=tmp_path, output_every=7 * watched.dt, vtu=False,
                check_every=3 * watched.dt, stop_when=lambda s: False)
    for name in ("_x", "_v", "_w", "_hist", "_whist"):
        np.testing.assert_array_equal(getattr(quiet, name), getattr(watched, name), err_msg=name)
