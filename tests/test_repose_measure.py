"""The AoR test's measurement pipeline on synthetic heaps of spheres (no DEM run)."""

import math

import numpy as np
import pytest

from demcal.aor.synthetic import gaussian_profile, sphere_heap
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
    """The heap is the touching cluster a photo sees: overhangs beyond the rim count."""
    cfg = build_config(preset="quick")                       # 40 mm disc, outlet at 40 mm
    c, _ = sphere_heap(gaussian_profile(15.0, 25.0), 1e-3, 38.0)   # touching spheres
    foot = c[np.argmax(c[:, 0])]                             # outermost sphere of the heap
    overhang = foot + np.outer(np.arange(1, 5), [2e-3, 0, 0])  # touching, out past the rim
    strays = np.array([[0.03, 0.0, 0.001],                   # fell past the rim, apart
                       [0.0, 0.0, 0.05],                     # still in the funnel
                       [0.0, 0.0, -0.01]])                   # falling below the disc
    cc = np.vstack([c, overhang, strays])
    rr = np.full(len(cc), 1e-3)
    on_disc, in_funnel = heap_selection(cfg, cc, rr)
    n = len(c)
    assert on_disc[: n + 4].all() and np.hypot(*overhang[-1, :2]) > 0.021
    assert on_disc[n + 4:].tolist() == [False, False, False]
    assert in_funnel[n + 4:].tolist() == [False, True, False]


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


@pytest.fixture(scope="module")
def gaussian_heaps():
    """1 mm spheres under a Gaussian surface (H = 30 mm, w = 50 mm: inflection points at
    ±25 mm, 18.2 mm high) on discs of 100 mm (complete), 80 mm (the rim cuts the flanks
    9 mm high: below the inflection points) and 44 mm (cut 21 mm high: above them)."""
    fn = gaussian_profile(30.0, 50.0)
    return {d: sphere_heap(fn, 1e-3, d) for d in (100.0, 80.0, 44.0)}


def _photo_angle(c, r, disc_mm, tmp_path):
    """The Gaussian angle of a side-view photo of the same spheres (the photo path)."""
    from demcal.aor import gaussian_aor
    from demcal.aor.image import photo_profile
    from demcal.aor.synthetic import Scene, particle_heap_photo, save_photo

    img = particle_heap_photo(c, r, Scene(width_px=560, height_px=300, mm_per_px=0.25, seed=3,
                                          disc_diameter_mm=disc_mm, extra={"heap_height_mm": 30}))
    save_photo(tmp_path / "heap.jpg", img)
    return gaussian_aor(photo_profile(tmp_path / "heap.jpg", mm_per_px=0.25).profile).angle_deg


@pytest.mark.parametrize("disc_mm", [100.0, 80.0])
def test_heap_cut_below_its_inflection_points_agrees_with_its_photo(gaussian_heaps, disc_mm, tmp_path):
    from demcal.aor.synthetic import gaussian_angle_deg

    c, r = gaussian_heaps[disc_mm]
    m = measure_heap(c, r, pixel_mm=0.25, disc_diameter=disc_mm * 1e-3)
    assert m.heap_shape == "heap" and m.fallback is None
    assert abs(m.fit.angle_deg - _photo_angle(c, r, disc_mm, tmp_path)) < 0.5
    assert abs(m.fit.angle_deg - gaussian_angle_deg(30.0, 50.0)) < 0.5
    if disc_mm == 80.0:
        assert min(m.edge_mm) > 8.0                  # the rim's wall, under the inflection points


def test_heap_cut_above_its_inflection_points_falls_back_to_the_line_fit(gaussian_heaps):
    c, r = gaussian_heaps[44.0]
    m = measure_heap(c, r, pixel_mm=0.25, disc_diameter=0.044)
    assert m.heap_shape == "truncated_above_inflection" and m.fit is None
    assert m.fallback == "line_fit" and "above its inflection points" in m.error
    assert min(m.edge_mm) > 30.0 * math.exp(-0.5)     # cut above the inflection height
    # the line through what is left of the flanks: between the slope at the cut (27°) and
    # the Gaussian's steepest (36°), never the rim's vertical wall
    assert 25.0 < m.line_fit.angle_deg < 36.0


def test_a_column_is_a_tower_not_a_failure():
    # a cylinder of spheres 20 mm wide and 30 mm tall: height/diameter 71.6°
    c, r = sphere_heap(lambda rho: np.where(rho < 10.0, 30.0, 0.0), 1e-3, 20.0)
    m = measure_heap(c, r, disc_diameter=0.04)
    assert m.heap_shape == "tower" and "tower" in m.note
    assert m.height_diameter_deg > 60.0


@pytest.mark.parametrize("shift_m", [0.0, 1e-8, -1e-8, 1e-11])
def test_overhang_profile_is_the_outer_envelope_a_photo_sees(shift_m):
    """A column with a ledge sticking out 8 mm high: beneath the ledge there is no material,
    but the side view (as a photo's upper contour) runs along the ledge's top.

    ``shift_m`` moves the whole heap by far less than a pixel: the render's grid is centred on
    the centroid, so the last bits of the centroid decide on which side of a pixel edge each
    flank falls (9.75 or 10.0 mm here for the render, 9.5 mm for the photo path)."""
    from demcal.aor import heap_profile
    from demcal.aor.image import image_profile
    from demcal.aor.render import silhouette_image

    c, _ = sphere_heap(lambda rho: np.where(rho < 6.0, 20.0, 0.0), 1e-3, 12.0)
    ledge = np.c_[np.arange(7e-3, 15e-3, 2e-3), np.zeros(4), np.full(4, 8e-3)]  # touching
    c = np.vstack([c, ledge]) + [shift_m, 0.0, 0.0]
    r = np.full(len(c), 1e-3)
    prof = heap_profile(c, r, pixel_mm=0.25, azimuths_deg=(0.0,))
    x0 = c[:, 0].mean() * 1e3                       # the profile is centred on the centroid
    under = np.abs(prof.x_mm - (11.0 - x0)) < 0.2   # over the ledge, where the foot is empty
    assert np.all(prof.y_mm[under] > 8.5)
    img, _ = silhouette_image(c, r, mm_per_px=0.25, azimuth_deg=0.0)
    photo = image_profile(np.where(img, 0, 255).astype(np.uint8), mm_per_px=0.25).profile
    assert prof.height_mm == pytest.approx(photo.height_mm, abs=0.25)
    # widths are whole pixels (0.25 mm) in both paths and each flank may land one pixel apart:
    # up to 2 px = 0.5 mm. The bound sits half a pixel beyond (0.625 mm), between the allowed
    # 2 px and the failing 3 px, so float noise in the centroid can never decide the test.
    px = 0.25
    assert abs(prof.base_width_mm - photo.base_width_mm) < 2.5 * px


def test_side_view_draws_the_per_flank_fit_through_the_fit_object(tmp_path, monkeypatch):
    from demcal.aor.fit import GaussianAoR

    c, r = cone_heap(30)
    h = 0.03 * math.tan(math.radians(30))
    keep = (c[:, 0] <= 0) | (c[:, 2] <= h - c[:, 0] * math.tan(math.radians(45)))
    m = measure_heap(c[keep], r[keep], azimuths_deg=(0.0,), per_flank=True)
    drawn = []
    real = GaussianAoR.evaluate
    monkeypatch.setattr(GaussianAoR, "evaluate",
                        lambda self, x: drawn.append(np.asarray(x)) or real(self, x))
    plot_heap_side(c[keep], r[keep], m, tmp_path / "side.png", disc_diameter=0.06)
    assert drawn and drawn[0].size == 400            # the curve is the fit's own (split) Gaussian
    assert (tmp_path / "side.png").is_file()


def test_a_low_flat_topped_heap_is_a_dome():
    # two layers of spheres, 20 mm across: height/diameter 22°, no Gaussian flank to fit
    c, r = sphere_heap(lambda rho: np.where(rho < 10.0, 4.0, 0.0), 1e-3, 40.0)
    m = measure_heap(c, r, disc_diameter=0.04)
    assert m.fit is None and m.heap_shape == "dome" and "no inflection point" in m.note
    assert m.height_diameter_deg < 45.0


def test_gaussian_refusal_by_the_height_of_the_inflection_points():
    """A Gaussian standing on the base has its inflection points at e^(-1/2) = 61 % of its
    crest; with its asymptote at y0 = -H they are at 2H·0.607 - H = 21 % of the crest
    height above the base: the cap of a taller Gaussian, refused (below 1/3)."""
    from demcal.aor import Profile, gaussian_aor
    from demcal.scenes.repose import DOME_INFLECTION_FRACTION, gaussian_refusal

    x = np.linspace(-60.0, 60.0, 241)
    for y0, refused in ((0.0, False), (-20.0, True)):          # crest 20 mm above the base
        H = 20.0 - y0                                           # the Gaussian's own height
        y = y0 + H * np.exp(-2.0 * x ** 2 / 40.0 ** 2)
        keep = y >= 0                                           # the base cuts the cap
        prof = Profile(x[keep], y[keep])
        fit = gaussian_aor(prof, inside_only=False)
        (_, yi), _ = fit.inflection_mm
        assert yi == pytest.approx(y0 + H * math.exp(-0.5), abs=0.05)
        why = gaussian_refusal(prof, fit)
        assert (why is not None) == refused
        if refused:
            assert yi < DOME_INFLECTION_FRACTION * prof.height_mm and "far below the base" in why


def test_a_dome_convex_to_its_foot_is_refused_with_its_best_gaussian():
    """A paraboloid heap (convex everywhere) on a larger disc: complete, not cut, and still no
    Gaussian angle; the refused fit is kept for the figure and the note says why."""
    c, r = sphere_heap(lambda rho: 16.0 * (1.0 - (rho / 30.0) ** 2), 1e-3, 64.0)
    m = measure_heap(c, r, pixel_mm=0.25, disc_diameter=0.08)
    assert m.heap_shape == "dome" and m.fit is None and m.fallback is None
    assert m.refused_fit is not None and "cap of a taller Gaussian" in m.note
    assert m.line_fit is not None
