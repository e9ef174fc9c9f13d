"""Simulated heaps → profile (demcal.aor.render), and agreement with photos of them."""


import imageio.v3 as iio
import numpy as np
import pytest

from demcal.aor import gaussian_aor, heap_particles, heap_profile, plot_profile_fit
from demcal.aor.image import photo_profile
from demcal.aor.synthetic import Scene, gaussian_angle_deg, gaussian_profile, particle_heap_photo, save_photo, sphere_heap
from demcal.errors import InputError


@pytest.fixture(scope="module")
def small_heap():
    # 1.5 mm spheres under a Gaussian surface (H = 30 mm, w = 50 mm) on a 100 mm disc
    fn = gaussian_profile(30.0, 50.0)
    c, r = sphere_heap(fn, 1.5e-3, 100.0)
    return fn, c, r


def test_single_sphere_profile_is_its_outline():
    r, z = 2e-3, 5e-3
    prof = heap_profile(np.array([[0.01, -0.02, z]]), np.array([r]), pixel_mm=0.25, azimuths_deg=(0,))
    # columns at x = k * 0.25 mm from the sphere's centre; height = z + sqrt(r^2 - x^2), in mm
    expected = 5.0 + np.sqrt(np.clip(2.0**2 - prof.x_mm**2, 0, None))
    assert prof.x_mm[0] == pytest.approx(-2.0) and prof.x_mm[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(prof.y_mm, expected, atol=1e-9)


def test_two_azimuths_average():
    # two spheres side by side along x: seen along y (azimuth 0) both show; along x they overlap
    c = np.array([[-2e-3, 0, 1e-3], [0.0, 0, 1e-3]])   # touching, r = 1 mm
    p0 = heap_profile(c, [1e-3, 1e-3], pixel_mm=0.5, azimuths_deg=(0,))
    p90 = heap_profile(c, [1e-3, 1e-3], pixel_mm=0.5, azimuths_deg=(90,))
    both = heap_profile(c, [1e-3, 1e-3], pixel_mm=0.5, azimuths_deg=(0, 90))
    assert p0.base_width_mm == pytest.approx(4.0) and p90.base_width_mm == pytest.approx(2.0)
    assert both.base_width_mm == pytest.approx(4.0)
    # at x = 0 (the centroid) azimuth 0 sees the gap between the spheres, 90 the crest
    i = int(np.flatnonzero(np.isclose(both.x_mm, 0.0))[0])
    j0 = int(np.flatnonzero(np.isclose(p0.x_mm, 0.0))[0])
    j90 = int(np.flatnonzero(np.isclose(p90.x_mm, 0.0))[0])
    assert both.y_mm[i] == pytest.approx(0.5 * (p0.y_mm[j0] + p90.y_mm[j90]))


def test_sphere_heap_matches_its_surface(small_heap):
    fn, c, r = small_heap
    fit = gaussian_aor(heap_profile(c, r, pixel_mm=0.5))
    assert abs(fit.angle_deg - gaussian_angle_deg(30.0, 50.0)) < 0.5
    assert abs(fit.xc) < 1.0           # centred on the heap's centroid


def test_strays_are_ignored(small_heap):
    fn, c, r = small_heap
    c2, r2 = sphere_heap(fn, 1.5e-3, 100.0, strays=12, seed=5)
    assert c2.shape[0] == c.shape[0] + 12
    assert heap_particles(c2, r2).size == c.shape[0]
    a, b = heap_profile(c, r), heap_profile(c2, r2)
    np.testing.assert_array_equal(a.x_mm, b.x_mm)
    np.testing.assert_allclose(a.y_mm, b.y_mm)


def test_removed_particles_nan_and_below_base_are_skipped(small_heap):
    fn, c, r = small_heap
    extra = np.array([[np.nan, np.nan, np.nan], [0.0, 0.0, -0.05]])
    a = heap_profile(c, r)
    b = heap_profile(np.vstack([c, extra]), np.concatenate([r, [1.5e-3, 1.5e-3]]))
    np.testing.assert_allclose(a.y_mm, b.y_mm)


def test_base_z_shifts_heights(small_heap):
    fn, c, r = small_heap
    a = heap_profile(c, r, azimuths_deg=(0,))
    b = heap_profile(c + [0, 0, 0.01], r, azimuths_deg=(0,), base_z=0.01)
    np.testing.assert_allclose(a.y_mm, b.y_mm, atol=1e-9)


def test_particle_heap_agrees_with_its_silhouette_photo(small_heap, tmp_path):
    fn, c, r = small_heap
    c2, r2 = sphere_heap(fn, 1.5e-3, 100.0, strays=6, seed=2)
    s = 0.25
    sim = gaussian_aor(heap_profile(c2, r2, pixel_mm=s, azimuths_deg=(0,)), per_flank=True)
    img = particle_heap_photo(c2, r2, Scene(width_px=560, height_px=300, mm_per_px=s, seed=3,
                                            disc_diameter_mm=100.0, extra={"heap_height_mm": 30}))
    save_photo(tmp_path / "heap.jpg", img)
    photo = gaussian_aor(photo_profile(tmp_path / "heap.jpg", mm_per_px=s).profile, per_flank=True)
    assert abs(photo.left_deg - sim.left_deg) < 0.5
    assert abs(photo.right_deg - sim.right_deg) < 0.5
    assert abs(photo.angle_deg - sim.angle_deg) < 0.5


def test_bad_particles_raise_input_error():
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        heap_profile(np.zeros((4, 2)), np.ones(4))
    with pytest.raises(InputError, match="radii"):
        heap_profile(np.zeros((4, 3)), np.ones(3))
    with pytest.raises(InputError, match="positive"):
        heap_profile(np.zeros((2, 3)), np.array([1e-3, -1e-3]))
    with pytest.raises(InputError, match="base"):
        heap_profile(np.array([[0, 0, -1.0]]), np.array([1e-3]))
    with pytest.raises(InputError, match="pixel_mm"):
        heap_profile(np.zeros((1, 3)), np.ones(1), pixel_mm=0)


def test_plot_profile_fit_writes_png(small_heap, tmp_path):
    fn, c, r = small_heap
    prof = heap_profile(c, r)
    out = tmp_path / "fit.png"
    plot_profile_fit(prof, gaussian_aor(prof), out, title="heap")
    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400
    assert img[..., :3].std() > 10          # something is drawn


def test_max_z_cuts_material_left_above_the_heap(small_heap):
    fn, c, r = small_heap
    # a column of touching spheres standing on the crest, up to 90 mm (a clogged funnel)
    top = c[np.argmax(c[:, 2])]
    col = np.array([[top[0], top[1], top[2] + 3e-3 * (k + 1)] for k in range(20)])
    c2, r2 = np.vstack([c, col]), np.concatenate([r, np.full(20, 1.5e-3)])
    assert heap_profile(c2, r2, azimuths_deg=(0,)).height_mm > 80
    a = heap_profile(c, r, azimuths_deg=(0,))
    b = heap_profile(c2, r2, azimuths_deg=(0,), max_z=top[2] + 1e-4)
    np.testing.assert_allclose(a.y_mm, b.y_mm)
