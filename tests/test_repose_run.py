"""The DEM angle-of-repose test end to end (quick preset): settles, fits, responds to the
parameters the study found significant, is reproducible.

The runs are shared between tests through one module-scoped cache: six quick runs in all
(base, the same seed again, another seed, and one run per lowered parameter; the base run is
the high side of every pair).
"""

import json
import math

import numpy as np
import pytest

from demcal.config.repose import build_config
from demcal.scenes.repose import run_repose

pytestmark = pytest.mark.slow

BASE = ["particles.seed=1"]
# Each pair lowers one particle-particle coefficient of the base (μs 0.6, μr 0.1,
# γ 0.05 J/m²), all else equal and the same seed. Above μs ≈ 0.2 the quick heap's AoR does
# not rise with μs (measured 50.8°, 45.9°, 45.2° at μs = 0.2, 0.6, 1.0), so the friction
# pair goes down to μs = 0.05, where the spheres slide off into a flat heap.
LOWERED = {
    "static_friction": "particle_particle.static_friction=0.05",
    "rolling_friction": "particle_particle.rolling_friction=0.02",
    "surface_energy": "particle_particle.surface_energy=0.0",
}


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    cache = {}
    root = tmp_path_factory.mktemp("repose")

    def get(name, sets=()):
        if name not in cache:
            out = root / name
            cfg = build_config(preset="quick", sets=[*BASE, *sets])
            cache[name] = (run_repose(cfg, out), out)
        return cache[name]

    return get


def test_quick_settles_with_a_good_fit(quick_run):
    res, out = quick_run("base")
    assert res.stopped_because == "settled"
    assert res.settled_time_s is not None and res.settled_time_s < res.simulated_time_s
    assert res.simulated_time_s < 3.0
    assert res.n_in_funnel == 0
    # all inserted; everything not on the disc fell off it: a sphere left outside the heap
    # rests by the rim (rolled off the heap's foot, alone or in a small group) or, alone,
    # on the disc face in a pore of the heap's base (no neighbour within the cluster's
    # 0.1 mm gap: seed 1 since the evening of 16 Dec has one, 5.9 mm from the axis with
    # gaps of 0.2-0.3 mm), nowhere else. (This asserted n_heap + n_removed >= 99 % until
    # 16 Dec; seeds 1-6 give 98.8-100 %, and which of them is lowest changes with the
    # summation order of the forces, so the count is bounded at 2 % and the property it
    # stood for is asserted instead.)
    rec = json.loads((out / "result.json").read_text())
    assert rec["n_inserted"] == res.n_particles
    final = np.load(out / "final_state.npz")
    apart = final["position"][~final["on_disc"]]
    apart_r = final["radius"][~final["on_disc"]]
    rim = 0.02                                   # the quick preset's disc radius, m
    by_rim = np.hypot(apart[:, 0], apart[:, 1]) > rim - 6e-3
    on_face = np.abs(apart[:, 2] - apart_r) < 1e-5          # resting on the disc face
    assert np.all(by_rim | on_face)
    assert np.count_nonzero(~by_rim) <= 2
    assert np.all(np.hypot(apart[:, 0], apart[:, 1]) < rim + 3e-3)
    assert np.all(apart[:, 2] < 6e-3)
    assert res.n_heap + res.n_removed >= 0.98 * res.n_particles
    assert res.n_removed > 0  # spheres that fall past the rim leave the run and are counted
    assert math.isfinite(res.angle_deg) and 15.0 < res.angle_deg < 60.0
    assert res.r_squared > 0.95
    assert math.isfinite(res.height_diameter_deg)


def test_result_json_and_files(quick_run):
    res, out = quick_run("base")
    rec = json.loads((out / "result.json").read_text())
    assert set(rec["aor"]) == {"angle_deg", "left_deg", "right_deg", "r_squared"}
    assert rec["aor"]["angle_deg"] == res.angle_deg
    assert rec["aor"]["angle_deg"] == pytest.approx((rec["aor"]["left_deg"] + rec["aor"]["right_deg"]) / 2)
    assert rec["n_particles"] == res.n_particles
    assert rec["stopped_because"] == "settled"
    assert rec["simulated_time_s"] > 0 and rec["wall_time_s"] > 0
    assert rec["seed"] == 1 and rec["code_version"]
    assert rec["config"]["particle_particle"]["surface_energy"] == 0.05
    assert rec["engine_runs"] == 1 and rec["heap_shape"] == "heap" and rec["fallback"] is None
    assert rec["refused_fit"] is None and rec["fit"]["w"] > 0
    for f in ("heap_side.png", "profile_fit.png", "final_state.npz", "trajectory.npz"):
        assert (out / f).is_file(), f
    assert any((out / "vtk").iterdir())
    final = np.load(out / "final_state.npz")
    assert final["position"].shape == (res.n_particles - res.n_removed, 3)
    assert int(final["on_disc"].sum()) == res.n_heap


def test_same_seed_identical(quick_run):
    a, out_a = quick_run("base")
    b, out_b = quick_run("base_again")
    assert b.angle_deg == a.angle_deg
    assert b.steps == a.steps
    np.testing.assert_array_equal(np.load(out_a / "final_state.npz")["position"],
                                  np.load(out_b / "final_state.npz")["position"])


def test_other_seed_within_3_degrees(quick_run):
    # measured (one engine run per pour, 16 Dec 09:27): seeds 1-6: 48.0°, 45.9°, 45.9°, 44.6°, 45.6°,
    # 49.5° (sd 1.8°, docs/repose.md "Tests and benchmark"): a 2° bound would not be honest;
    # the restart-per-batch pour gave 45.0°, 46.5°, 42.0°
    a, _ = quick_run("base")
    b, _ = quick_run("seed2", ["particles.seed=2"])
    assert b.r_squared > 0.95
    assert b.angle_deg != a.angle_deg  # the seed does change the packing
    assert abs(b.angle_deg - a.angle_deg) < 3.0


@pytest.mark.parametrize("factor", list(LOWERED))
def test_aor_rises_with_factor(quick_run, factor):
    high, _ = quick_run("base")
    low, low_out = quick_run(f"low_{factor}", [LOWERED[factor]])
    assert low.stopped_because == "settled"
    rec = json.loads((low_out / "result.json").read_text())
    if rec["heap_shape"] == "dome":       # refused: the best Gaussian is kept and says why
        assert rec["fit"] is None and rec["refused_fit"]["w"] > 0
        assert len(rec["refused_fit"]["inflection_mm"]) == 2
    # the lowered runs leave low, flat-topped heaps on which the Gaussian fit may refuse
    # (inflection points outside the profile); height/diameter measures every heap
    assert high.height_diameter_deg > low.height_diameter_deg + 5.0, (
        factor, low.height_diameter_deg, high.height_diameter_deg)
    assert high.heap_height_mm > low.heap_height_mm
    if math.isfinite(low.angle_deg):
        assert high.angle_deg > low.angle_deg + 2.0, (factor, low.angle_deg, high.angle_deg)
