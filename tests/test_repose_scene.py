"""Building the AoR scene: walls (analytic or STL), domain box, settled criterion."""

import numpy as np
import pytest

from demcal.config.repose import build_config
from demcal.dem.walls import ConeWall, DiscWall, MeshWall
from demcal.errors import InputError
from demcal.scenes.repose import SettledCriterion, build_walls, domain_box, initial_particles


def test_analytic_walls_match_config():
    cfg = build_config(preset="quick")
    funnel, disc = build_walls(cfg)
    assert isinstance(funnel, ConeWall) and isinstance(disc, DiscWall)
    assert funnel.center[2] == pytest.approx(cfg.funnel.outlet_height)
    assert funnel.radius_bottom == pytest.approx(cfg.funnel.outlet_diameter / 2)
    assert funnel.radius_top == pytest.approx(cfg.funnel.top_diameter / 2)
    assert disc.radius == pytest.approx(cfg.disc.diameter / 2) and disc.center[2] == 0.0


def test_stl_walls(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    path = tmp_path / "disc.stl"
    trimesh.creation.cylinder(radius=20.0, height=1.0, sections=32).export(path)  # mm
    cfg = build_config(preset="quick", sets=[f'disc.stl="{path}"', "disc.stl_scale=0.001"])
    funnel, disc = build_walls(cfg)
    assert isinstance(disc, MeshWall)
    assert np.abs(disc.vertices[:, :2]).max() == pytest.approx(0.02, rel=1e-6)
    cfg = build_config(preset="quick", sets=[f'funnel.stl="{tmp_path / "none.stl"}"'])
    with pytest.raises(InputError, match="no such STL file"):
        build_walls(cfg)


def test_domain_contains_fill_and_ends_below_disc():
    cfg = build_config(preset="quick")
    r, x = initial_particles(cfg)
    lo, hi = domain_box(cfg, float(x[:, 2].max() + r.max()))
    assert np.all(x - r[:, None] > lo) and np.all(x + r[:, None] < hi)
    assert lo[2] < 0 and hi[0] > cfg.disc.diameter / 2


class _FakeState:
    """Just the two attributes the criterion reads, set by hand."""

    def __init__(self):
        self.time, self.n_particles, self._ke = 0.0, 10, 0.0

    def kinetic_energy(self):
        return self._ke


def test_settled_criterion_needs_the_hold_time():
    crit = SettledCriterion(threshold=1e-10, hold_time=0.1)
    s = _FakeState()
    # (time, total kinetic energy of the 10 particles): quiet at 0, a burst, a short quiet
    # spell broken at 0.20, then quiet from 0.25 on
    seq = [(0.00, 0.0), (0.05, 1e-6), (0.10, 5e-10), (0.15, 5e-10), (0.20, 2e-9),
           (0.25, 5e-10), (0.30, 5e-10), (0.35, 5e-10)]
    out = []
    for t, ke in seq:  # total energy of 10 particles
        s.time, s._ke = t, ke
        out.append(crit(s))
    assert out == [False] * 7 + [True]
    assert crit.settled_since == pytest.approx(0.25)


def test_factory_inserts_at_the_feed_rate():
    from demcal.scenes.repose import simulate_pour

    # 4000 /s in batches every 10 ms = 40 per batch, at t = 0, 10, 20, 30, 40 ms: 200 by 50 ms
    cfg = build_config(preset="quick", sets=["particles.count=300", "run.t_end=0.05", "run.output_every=1000"])
    pour = simulate_pour(cfg)
    assert pour.n_inserted == 200
    assert pour.engine_runs == 1          # one engine run: the batches are inserted into it
    assert pour.stopped_because == "t_end"
    assert abs(pour.simulated_time_s - 0.05) < pour.dt
    # inserted at rest in the upper half of the funnel, then falling freely: nothing below
    # the outlet yet (the first batch has fallen at most g t²/2 = 12 mm)
    assert pour.position.shape == (200, 3)
    assert np.all(pour.position[:, 2] > cfg.funnel.outlet_height)


def test_packed_fill_pours():
    from demcal.scenes.repose import simulate_pour

    cfg = build_config(preset="quick", sets=["particles.count=150", "particles.fill=packed",
                                             "particle_particle.surface_energy=0", "run.t_end=0.12",
                                             "run.output_every=1000"])
    pour = simulate_pour(cfg)
    assert pour.n_inserted == 150 and pour.engine_runs == 1
    assert np.any(pour.position[:, 2] < cfg.funnel.outlet_height)  # some have left the funnel


def test_rim_occupancy_counts_resting_spheres_on_the_outer_ring():
    from demcal.scenes.repose import rim_occupancy

    cfg = build_config(preset="quick")                       # 40 mm disc, 1 mm spheres
    r = 1e-3
    n = int(np.pi * 0.04 / (2 * r))                          # spheres to line the whole rim
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.c_[(0.02 - r) * np.cos(a), (0.02 - r) * np.sin(a), np.full(n, r)]
    still = np.zeros((n, 3))
    radii = np.full(n, r)
    assert rim_occupancy(cfg, ring, radii, still) == pytest.approx(1.0, abs=0.02)
    half = a < np.pi
    assert rim_occupancy(cfg, ring[half], radii[half], still[half]) == pytest.approx(0.5, abs=0.02)
    moving = np.tile([0.0, 0.0, -0.5], (n, 1))               # falling past: not the heap's foot
    assert rim_occupancy(cfg, ring, radii, moving) == 0.0
    inner = ring * [0.5, 0.5, 1.0]                           # resting, but well inside the rim
    assert rim_occupancy(cfg, inner, radii, still) == 0.0


def test_stop_feed_is_checked():
    assert build_config(preset="paper").particles.stop_feed == "rim"
    assert build_config(preset="quick").particles.stop_feed == "count"
    with pytest.raises(InputError, match="stop_feed"):
        build_config(preset="quick", sets=["particles.stop_feed=never"])
    with pytest.raises(InputError, match="rim_fraction"):
        build_config(preset="quick", sets=["particles.rim_fraction=0"])


def test_stop_when_settled_false_runs_to_t_end():
    """The study stops every run at 3 s: with ``run.stop_when_settled = false`` a run that is
    quiet from the first check still runs to ``t_end`` and records when it became quiet."""
    from demcal.scenes.repose import simulate_pour

    base = ["particles.count=20", "particles.fill=packed", "run.t_end=0.05",
            "run.output_every=1000", "run.settled_kinetic_energy=1e3", "run.settled_hold_time=0"]
    stops = simulate_pour(build_config(preset="quick", sets=base))
    assert stops.stopped_because == "settled" and stops.simulated_time_s < 0.02
    full = simulate_pour(build_config(preset="quick", sets=base + ["run.stop_when_settled=false"]))
    assert full.stopped_because == "t_end"
    assert full.simulated_time_s == pytest.approx(0.05, abs=full.dt)
    assert full.settled_since == pytest.approx(stops.settled_since)
    assert build_config(preset="paper").run.stop_when_settled is True   # issue 34: same heap
    assert build_config(preset="quick").run.stop_when_settled is True
    with pytest.raises(InputError, match="stop_when_settled"):
        build_config(preset="quick", sets=["run.stop_when_settled=3"])


def test_settle_probe_is_the_settle_stop_bit_for_bit():
    """``run.settle_probes`` keeps, while the run goes on, the heap a settle stop with that
    hold ends with: a stop only breaks the loop, so the probe's state is the stopped
    run's bit for bit (what lets one 3 s run compare the stop rules, issue 34)."""
    from demcal.scenes.repose import simulate_pour

    base = ["particles.count=60", "particles.fill=packed", "particle_particle.surface_energy=0",
            "run.t_end=1.0", "run.output_every=1000", "run.settled_kinetic_energy=1e-8",
            "run.settled_hold_time=0.03"]
    stop = simulate_pour(build_config(preset="quick", sets=base))
    assert stop.stopped_because == "settled" and stop.settle_probes == []
    on = simulate_pour(build_config(preset="quick", sets=base + [
        "run.stop_when_settled=false", "run.settle_probes=[0.03, 0.01]"]))
    assert on.stopped_because == "t_end"
    by_scope = {sc: [s for s in on.settle_probes if s.scope == sc] for sc in ("all", "base")}
    assert [s.hold_s for s in by_scope["all"]] == [0.01, 0.03]
    assert [s.hold_s for s in by_scope["base"]] == [0.01, 0.03]
    short, same = by_scope["all"]
    assert same.steps == stop.steps and same.time_s == stop.simulated_time_s
    assert same.settled_since_s == stop.settled_since
    np.testing.assert_array_equal(same.position, stop.position)
    np.testing.assert_array_equal(same.radius, stop.radius)
    assert short.time_s < same.time_s and short.particle_steps < same.particle_steps
    # the rule on the spheres above the disc only: its probe is its stop, bit for bit,
    # and it never stops later than the rule on all spheres
    stop_base = simulate_pour(build_config(preset="quick", sets=base + ["run.settle_scope=base"]))
    probe_base = by_scope["base"][1]
    assert probe_base.steps == stop_base.steps <= stop.steps
    np.testing.assert_array_equal(probe_base.position, stop_base.position)
    with pytest.raises(InputError, match="settle_probes"):
        build_config(preset="quick", sets=["run.settle_probes=[-0.1]"])


def test_settle_probes_in_result_json(tmp_path):
    """A probe at the run's own hold is its final heap: the same figures, profile RMS 0;
    the run's record also carries its time-step fraction."""
    import json
    import math

    from demcal.scenes.repose import run_repose

    cfg = build_config(preset="quick", sets=[
        "particles.count=60", "particles.fill=packed", "particle_particle.surface_energy=0",
        "run.t_end=1.0", "run.output_every=1000", "run.settled_kinetic_energy=1e-8",
        "run.settled_hold_time=0.03", "run.settle_probes=[0.01, 0.03]"])
    res = run_repose(cfg, tmp_path)
    rec = json.loads((tmp_path / "result.json").read_text())
    assert rec["dt_rayleigh_fraction"] == cfg.run.dt_rayleigh_fraction
    short, same = [p for p in rec["settle_probes"] if p["scope"] == "all"]
    assert same["hold_s"] == 0.03 and same["time_s"] == rec["simulated_time_s"]
    assert same["steps"] == rec["steps"] and same["n_heap"] == rec["n_heap"]
    assert same["height_diameter_deg"] == res.height_diameter_deg
    assert same["heap_shape"] == rec["heap_shape"]
    assert same["profile_rms_mm"] == 0.0 or same["profile_rms_mm"] is None and rec["profile"] is None
    assert short["time_s"] < same["time_s"]
    assert math.isfinite(short["height_diameter_deg"])
