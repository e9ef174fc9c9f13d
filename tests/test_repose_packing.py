"""Initial fill of the funnel: radii distribution, no overlaps, all inside, seeded."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from demcal.config.repose import build_config
from demcal.scenes.packing import Frustum, pack_in_funnel, radii_for_mass, sphere_mass, truncated_normal_radii
from demcal.scenes.repose import funnel_frustum, initial_particles


def _segment_distance(rho, z, a, b):
    """Distance in the (rho, z) half-plane from points to the segment a-b (independent check)."""
    p = np.stack([rho, z], axis=1)
    a, b = np.asarray(a, float), np.asarray(b, float)
    t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


def _check_packing(x, r, f: Frustum):
    # no overlaps
    pairs = cKDTree(x).query_pairs(2 * r.max(), output_type="ndarray")
    if len(pairs):
        d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
        assert (d - r[pairs[:, 0]] - r[pairs[:, 1]]).min() > 0
    rho = np.hypot(x[:, 0], x[:, 1])
    # above the outlet plane, inside the cone (or the column over its top), clear of its wall
    assert np.all(x[:, 2] - r >= f.z_bottom)
    wall_r = f.radius_bottom + (f.radius_top - f.radius_bottom) * np.clip((x[:, 2] - f.z_bottom) / f.height, 0, 1)
    assert np.all(rho + r <= wall_r + 1e-12)
    d = _segment_distance(rho, x[:, 2], (f.radius_bottom, f.z_bottom), (f.radius_top, f.z_top))
    assert np.all(d >= r)


@pytest.mark.parametrize("n", [1, 200, 3000])
def test_no_overlap_inside_funnel(n):
    f = Frustum(z_bottom=0.06, radius_bottom=0.007, radius_top=0.02, height=0.03)
    rng = np.random.default_rng(3)
    r = truncated_normal_radii(n, 1e-3, 1e-4, 3.0, rng)
    x = pack_in_funnel(r, f, rng)
    assert x.shape == (n, 3)
    _check_packing(x, r, f)


def test_loose_and_low():
    # the fill is loose (volume fraction well under random close packing) and starts at the outlet
    f = Frustum(z_bottom=0.0, radius_bottom=0.01, radius_top=0.03, height=0.2)
    rng = np.random.default_rng(0)
    r = truncated_normal_radii(2000, 1e-3, 1e-4, 3.0, rng)
    x = pack_in_funnel(r, f, rng)
    top = x[:, 2].max()
    h = top - f.z_bottom
    r_top = f.radius_bottom + (f.radius_top - f.radius_bottom) * h / f.height
    vol = math.pi * h / 3 * (f.radius_bottom**2 + f.radius_bottom * r_top + r_top**2)
    phi = (4 / 3 * math.pi * r**3).sum() / vol
    assert 0.2 < phi < 0.5
    assert x[:, 2].min() - f.z_bottom < 3 * r.max()


def test_overflow_fills_column_above_top():
    f = Frustum(z_bottom=0.0, radius_bottom=0.006, radius_top=0.01, height=0.005)
    rng = np.random.default_rng(1)
    r = np.full(400, 1e-3)
    x = pack_in_funnel(r, f, rng)
    assert x[:, 2].max() > f.z_top
    _check_packing(x, r, f)


def test_truncated_normal_moments():
    rng = np.random.default_rng(5)
    r = truncated_normal_radii(200_000, 1e-3, 1e-4, 3.0, rng)
    assert r.min() >= 0.7e-3 and r.max() <= 1.3e-3
    # truncation at ±3 sd shrinks the sd by a factor 0.98658 (textbook truncated normal)
    phi3 = math.exp(-4.5) / math.sqrt(2 * math.pi)
    sd_factor = math.sqrt(1 - 2 * 3 * phi3 / math.erf(3 / math.sqrt(2)))
    assert r.mean() == pytest.approx(1e-3, abs=1e-6)
    assert r.std() == pytest.approx(1e-4 * sd_factor, rel=0.01)


def test_radii_for_mass():
    rng = np.random.default_rng(2)
    r = radii_for_mass(0.01, 1500.0, 1e-3, 1e-4, 3.0, rng)
    m = sphere_mass(r, 1500.0)
    assert m.sum() >= 0.01 and m.sum() - m[-1] < 0.01


def test_seeded():
    cfg = build_config(preset="quick", sets=["particles.seed=7"])
    r1, x1 = initial_particles(cfg)
    r2, x2 = initial_particles(cfg)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_array_equal(x1, x2)
    r3, x3 = initial_particles(build_config(preset="quick", sets=["particles.seed=8"]))
    assert not np.array_equal(x1, x3)
    _check_packing(x1, r1, funnel_frustum(cfg))


def test_paper_preset_fits_and_is_fast():
    cfg = build_config(preset="paper")
    r, x = initial_particles(cfg)
    assert len(r) == cfg.particles.count
    _check_packing(x, r, funnel_frustum(cfg))


def test_factory_batch_avoids_obstacles_and_stays_in_zone():
    f = Frustum(z_bottom=0.075, radius_bottom=0.016, radius_top=0.022, height=0.015)
    rng = np.random.default_rng(4)
    obs_r = truncated_normal_radii(150, 1e-3, 1e-4, 3.0, rng)
    obs_x = pack_in_funnel(obs_r, f, rng)  # the lower part of the zone is occupied
    new_r = truncated_normal_radii(3000, 1e-3, 1e-4, 3.0, rng)
    x = pack_in_funnel(new_r, f, rng, z_max=f.z_top, obstacles=(obs_x, obs_r), order="random")
    m = len(x)
    assert 0 < m < 3000  # the zone holds only so many
    assert np.all(x[:, 2] <= f.z_top)
    _check_packing(np.vstack([obs_x, x]), np.concatenate([obs_r, new_r[:m]]), f)
