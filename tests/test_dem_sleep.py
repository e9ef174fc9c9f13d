"""Sleeping spheres (demcal.dem.sleep): a sphere at rest sleeps, a struck one wakes, a
sleeping column falls when its base moves away, and sleeping changes nothing it should not
(no sleeper: the run without the rule to the bit; a checkpoint: the same continuation)."""

import math

import numpy as np
import pytest

from demcal.dem.materials import InteractionPair, Material
from demcal.dem.motion import Translation
from demcal.dem.simulation import ParticleSet, Simulation
from demcal.dem.sleep import SleepRule
from demcal.dem.walls import CylinderWall, MovingWall, PlaneWall
from demcal.errors import InputError

R = 1e-3
SOIL = Material("soil", density=1500.0, shear_modulus=1e6, poisson=0.3)
STEEL = Material("steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)
PAIRS = [InteractionPair(("soil", "soil"), restitution=0.4, static_friction=0.6,
                         rolling_friction=0.1, surface_energy=0.05),
         InteractionPair(("soil", "steel"), restitution=0.5, static_friction=0.5,
                         rolling_friction=0.1)]
#: a short hold, so that the tests' spheres fall asleep within a few hundredths of a second
RULE = SleepRule(hold_time=0.005)
FLOOR = PlaneWall(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), material="steel")


def _sim(pos, walls, *, sleep=RULE, velocity=None, rad=None, **kw):
    pos = np.atleast_2d(np.asarray(pos, float))
    rad = np.full(len(pos), R) if rad is None else rad
    ps = ParticleSet(position=pos, radius=rad, material="soil", velocity=velocity)
    return Simulation([SOIL, STEEL], PAIRS, ps, walls, sleep=sleep, rolling_model="C", **kw)


def _run_until(sim, cond, t_max, every=1e-3):
    sim.run(sim.time + t_max, check_every=every, stop_when=cond)
    return sim


def test_a_sphere_at_rest_falls_asleep_and_wakes_when_struck():
    sim = _sim([0.0, 0.0, R], [FLOOR])
    _run_until(sim, lambda s: s.n_asleep == 1, 0.1)
    assert sim.n_asleep == 1, "a sphere resting on the floor never fell asleep"
    t_sleep = sim.time
    x0 = sim.positions[0].copy()
    sim.run(t_sleep + 0.01)               # asleep: not integrated, not one bit moves
    assert sim.n_asleep == 1
    np.testing.assert_array_equal(sim.positions[0], x0)
    assert np.all(sim.velocities[0] == 0.0)
    # a second sphere comes down on its shoulder at 0.3 m/s
    sim.insert([[0.8 * R, 0.0, 3.3 * R]], [R], "soil", velocity=[[0.0, 0.0, -0.3]])
    woke = []
    _run_until(sim, lambda s: woke.append(s.asleep[0]) or False, 0.01, every=1e-4)
    assert not all(woke), "the struck sphere stayed asleep"
    assert not sim.asleep[0]
    assert np.linalg.norm(sim.positions[0] - x0) > 1e-6   # pushed aside (m)
    assert sim.sleep_summary()["woke"] >= 1


def test_a_sleeping_column_falls_when_its_base_wall_moves_away():
    """Three cohesive spheres stacked on a plate sleep; the plate then drops at 0.2 m/s:
    every sphere wakes and comes down (a sleeper left behind would hang in the air)."""
    t_move = 0.06
    plate = MovingWall(FLOOR, Translation((0.0, 0.0, -0.2), start_time=t_move))
    # a slight zigzag, so that the column also leans over as it falls
    pos = [[0.0, 0.0, R], [0.05 * R, 0.0, 3 * R], [0.0, 0.0, 5 * R]]
    sim = _sim(pos, [plate], domain_min=(-0.05, -0.05, -0.1), domain_max=(0.05, 0.05, 0.05))
    sim.run(t_move - sim.dt)
    assert sim.n_asleep == 3, f"the column at rest: {sim.n_asleep} of 3 asleep"
    z0 = sim.positions[:, 2].copy()
    sim.run(t_move + 0.03)                 # the plate has gone down 6 mm
    assert sim.n_asleep == 0
    drop = z0 - sim.positions[:, 2]
    assert np.all(drop > 2e-3), f"spheres left behind: drop {drop} m"


def _pile(sleep, n=60, seed=7):
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(4)] * 3, indexing="ij"), -1).reshape(-1, 3)[:n]
    pos = (g - 1.5) * 2.6e-3 + rng.uniform(-1e-4, 1e-4, (n, 3))
    pos[:, 2] = g[:, 2] * 2.6e-3 + 2e-3
    walls = [FLOOR, CylinderWall(center=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), radius=7e-3,
                                 length=0.03, material="steel")]
    return _sim(pos, walls, sleep=sleep, rad=rng.uniform(0.9e-3, 1.1e-3, n),
                velocity=rng.normal(0, 0.05, (n, 3)))


def test_with_no_sphere_asleep_the_run_is_the_run_without_sleeping():
    """A rule no sphere can meet changes not one bit (the unfused check steps included)."""
    a = _pile(None)
    b = _pile(SleepRule(speed=1e-30, wake_speed=1e-30, hold_time=1e-3))
    a.run(0.03)
    b.run(0.03)
    assert b.sleep_summary()["fell_asleep"] == 0
    for name in ("positions", "velocities", "angular_velocities"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_a_settling_pile_sleeps_and_restarts_from_a_checkpoint_bit_for_bit(tmp_path):
    sim = _pile(RULE)
    sim.run(0.15)
    s = sim.sleep_summary()
    assert sim.n_asleep > 30, f"only {sim.n_asleep} of 60 asleep in a settled pile"
    assert 0.0 < s["particle_steps_saved_fraction"] < 1.0
    assert s["particle_steps"] == 60 * sim.step_count
    ck = tmp_path / "ck.npz"
    sim.save_checkpoint(ck)
    other = Simulation.load_checkpoint(ck)
    assert other.sleep == RULE and other.n_asleep == sim.n_asleep
    sim.run(0.2)
    other.run(0.2)
    for name in ("positions", "velocities", "angular_velocities", "asleep"):
        np.testing.assert_array_equal(getattr(sim, name), getattr(other, name))
    assert other.sleep_summary() == sim.sleep_summary()


def test_a_settled_pile_with_sleepers_lies_where_the_pile_without_lies():
    """Sleeping stops a pile that has come to rest: its spheres end within a small fraction
    of a radius of where the same pile ends without sleeping (same start, same steps up to
    the moment they fall asleep)."""
    a = _pile(None)
    b = _pile(RULE)
    a.run(0.25)
    b.run(0.25)
    assert b.n_asleep > 30
    shift = np.linalg.norm(a.positions - b.positions, axis=1)
    assert np.median(shift) < 0.05 * R, f"median shift {np.median(shift) / R:.3g} R"


@pytest.mark.parametrize("kw", [{"speed": 0.0}, {"hold_time": -1.0},
                                {"wake_speed": math.nan}, {"check_fraction": 0.0},
                                {"speed": 2e-3, "wake_speed": 1e-3}])
def test_a_bad_rule_is_a_clear_error(kw):
    with pytest.raises(InputError, match="sleep"):
        SleepRule(**kw)


def test_sleep_must_be_a_rule():
    with pytest.raises(InputError, match="SleepRule"):
        _sim([0.0, 0.0, R], [FLOOR], sleep=True)
