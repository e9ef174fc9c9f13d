"""The AoR test's measurement pipeline on synthetic heaps of spheres (no DEM run)."""

import math

import numpy as np
import pytest

from demcal.config.repose import build_config
from demcal.scenes.repose import heap_selection, measure_heap, plot_heap_side


def cone_heap(theta_deg, base_r=0.03, r=1e-3, seed=0):
    """Spheres filling a cone of base radius ``base_r`` and slope ``theta_deg`` on z = 0 (m)."""
    rng = np.random.default_rng(seed)
    s = 2 * r
    g = np.arange(-base_r, base_r + s, s)
    X, Y, Z = np.meshgrid(g, g, np.arange(r, base_r * 2, s * math.sqrt(3) / 2), indexing="ij")
    p = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)
    p[:, :2] += rng.uniform(-0.3 * r, 0.3 * r, (len(p), 2))
    h = base_r * math.tan(math.radians(theta_deg))
    rho = np.hypot(p[:, 0], p[:, 1])
    keep = p[:, 2] <= h * (1 - rho / base_r)
    return p[keep], np.full(int(keep.sum()), r)


@pytest.fixture(scope="module")
def cones():
    return {th: measure_heap(*cone_heap(th)) for th in (20, 30, 40)}


def test_cone_angles(cones):
    for th, m in cones.items():
        assert m.error is None
        assert m.fit.r_squared > 0.95
        # the Gaussian's inflection slope is steeper than a cone's flank by a few degrees
        assert th - 1 < m.fit.angle_deg < th + 6
        assert abs(m.fit.left_deg - m.fit.right_deg) < 2
        # height/diameter of the sphere silhouette: arctan(2H/D) of the cone itself
        assert m.height_diameter_deg == pytest.approx(th, abs=2.0)
        # straight lines through 20-80 % of the height: the cone's own slope
        assert m.line_fit.angle_deg == pytest.approx(th, abs=1.5)
    angles = [cones[th].fit.angle_deg for th in sorted(cones)]
    assert angles == sorted(angles)


def test_empty_heap_is_reported_not_raised():
    m = measure_heap(np.zeros((0, 3)), np.zeros(0))
    assert m.fit is None and "no particles" in m.error


def test_heap_selection():
    cfg = build_config(preset="quick")
    # on the disc, hanging at its rim (20 mm + 1.5 mm), gone past it, in the funnel, falling below
    c = np.array([[0, 0, 0.001], [0.0215, 0, 0.0], [0.03, 0, 0.001], [0, 0, 0.05], [0, 0, -0.01]])
    r = np.full(5, 1e-3)
    on_disc, in_funnel = heap_selection(cfg, c, r)
    assert on_disc.tolist() == [True, True, False, False, False]
    assert in_funnel.tolist() == [False, False, False, True, False]


def test_side_view_png(tmp_path, cones):
    c, r = cone_heap(30)
    plot_heap_side(c, r, cones[30], tmp_path / "side.png", disc_diameter=0.06, title="cone 30°")
    import imageio.v3 as iio

    img = iio.imread(tmp_path / "side.png")
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400


def test_per_flank_on_a_lopsided_heap():
    # a cone of 30° cut to 45° on its right side (x > 0): separate flank fits tell them apart
    c, r = cone_heap(30)
    h = 0.03 * math.tan(math.radians(30))
    right = c[:, 0] > 0
    keep = ~right | (c[:, 2] <= h - c[:, 0] * math.tan(math.radians(45)))
    m = measure_heap(c[keep], r[keep], azimuths_deg=(0.0,), per_flank=True)
    assert m.fit.right_deg > m.fit.left_deg + 5
    assert m.fit.angle_deg == pytest.approx((m.fit.left_deg + m.fit.right_deg) / 2)
