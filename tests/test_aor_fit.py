"""Fits of heap profiles (demcal.aor.fit) against analytic and numerical answers."""

import math

import numpy as np
import pytest

from demcal.aor import Profile, gaussian, gaussian_aor, height_diameter_aor, line_fit_aor, split_gaussian
from demcal.errors import InputError


def max_slope_deg(x, y):
    """Independent check: the steepest slope of a finely sampled curve, left and right of the crest."""
    d = np.gradient(y, x)
    k = int(np.argmax(y))
    return math.degrees(math.atan(d[:k].max())), math.degrees(math.atan(-d[k:].min()))


@pytest.mark.parametrize("y0, A, xc, w", [
    (0.0, 3000.0, 0.0, 60.0),
    (-1.5, 2500.0, 4.0, 70.0),     # offset base, off-centre crest
    (2.0, 1200.0, -3.0, 45.0),
    (0.0, 5000.0, 0.0, 55.0),      # steep
])
def test_gaussian_recovers_known_angle(y0, A, xc, w):
    x = np.linspace(-75, 75, 451)
    y = gaussian(x, y0, A, xc, w)
    S = 2 * A * math.exp(-0.5) / (w**2 * math.sqrt(math.pi / 2))
    expected = math.degrees(math.atan(S))
    # the formula is the maximum slope of the curve (checked numerically on a fine grid)
    xf = np.linspace(-75, 75, 200001)
    left, right = max_slope_deg(xf, gaussian(xf, y0, A, xc, w))
    assert left == pytest.approx(expected, abs=1e-3) and right == pytest.approx(expected, abs=1e-3)
    fit = gaussian_aor(Profile(x, y))
    assert abs(fit.angle_deg - expected) < 0.1
    assert fit.left_deg == fit.right_deg == fit.angle_deg
    assert fit.r_squared > 0.999999
    assert fit.A == pytest.approx(A, rel=1e-4) and fit.w == pytest.approx(w, rel=1e-4)
    assert fit.xc == pytest.approx(xc, abs=1e-3) and fit.y0 == pytest.approx(y0, abs=1e-3)
    (xl, _), (xr, _) = fit.inflection_mm
    assert xl == pytest.approx(xc - w / 2, abs=1e-3) and xr == pytest.approx(xc + w / 2, abs=1e-3)


def test_gaussian_with_noise_within_tenth_degree_and_honest_stderr():
    rng = np.random.default_rng(3)
    x = np.linspace(-75, 75, 400)
    A, w = 3200.0, 65.0
    expected = math.degrees(math.atan(2 * A * math.exp(-0.5) / (w**2 * math.sqrt(math.pi / 2))))
    angles, ses = [], []
    for _ in range(30):
        fit = gaussian_aor(Profile(x, gaussian(x, 0.0, A, 0.0, w) + rng.normal(0, 0.3, x.size)))
        angles.append(fit.angle_deg)
        ses.append(fit.stderr["angle_deg"])
    assert abs(np.mean(angles) - expected) < 0.1
    assert max(abs(a - expected) for a in angles) < 0.1
    # the reported standard error matches the scatter over noise realisations
    assert 0.6 < np.std(angles, ddof=1) / np.mean(ses) < 1.6


def test_per_flank_recovers_each_flank():
    x = np.linspace(-80, 80, 641)
    H, wl, wr, xc = 42.0, 55.0, 78.0, -4.0
    y = split_gaussian(x, 0.0, H, xc, wl, wr)
    exp_l = math.degrees(math.atan(2 * H * math.exp(-0.5) / wl))
    exp_r = math.degrees(math.atan(2 * H * math.exp(-0.5) / wr))
    xf = np.linspace(-80, 80, 400001)
    nl, nr = max_slope_deg(xf, split_gaussian(xf, 0.0, H, xc, wl, wr))
    assert nl == pytest.approx(exp_l, abs=2e-3) and nr == pytest.approx(exp_r, abs=2e-3)
    fit = gaussian_aor(Profile(x, y + np.random.default_rng(0).normal(0, 0.2, x.size)),
                       per_flank=True)
    assert abs(fit.left_deg - exp_l) < 0.1 and abs(fit.right_deg - exp_r) < 0.1
    assert fit.angle_deg == pytest.approx((fit.left_deg + fit.right_deg) / 2)
    assert fit.per_flank and fit.w_left == pytest.approx(wl, rel=0.01)


def test_per_flank_on_symmetric_heap_equals_single_fit():
    x = np.linspace(-70, 70, 281)
    y = gaussian(x, 0.0, 2800.0, 0.0, 60.0)
    a, b = gaussian_aor(Profile(x, y)), gaussian_aor(Profile(x, y), per_flank=True)
    assert b.left_deg == pytest.approx(a.angle_deg, abs=1e-4)
    assert b.right_deg == pytest.approx(a.angle_deg, abs=1e-4)


def test_cone_profile_fits_robustly():
    # a real heap is nearer a cone than a Gaussian: the fit must still converge sensibly
    x = np.linspace(-75, 75, 301)
    y = np.clip(50 - np.tan(np.radians(35)) * (np.sqrt(x**2 + 15**2) - 15), 0, None)
    fit = gaussian_aor(Profile(x, y))
    assert fit.r_squared > 0.99
    assert 30 < fit.angle_deg < 42


def test_height_diameter_of_a_cone():
    x = np.linspace(-60, 60, 241)
    y = 40.0 * (1 - np.abs(x) / 60)
    assert height_diameter_aor(Profile(x, y)) == pytest.approx(math.degrees(math.atan(80 / 120)))


def test_line_fit_on_straight_flanks():
    x = np.linspace(-60, 60, 481)
    y = np.where(x < 0, 60 + np.tan(np.radians(40)) * x, 60 - np.tan(np.radians(33)) * x)
    y = np.clip(y, 0, None)
    line = line_fit_aor(Profile(x, y))
    assert line.left_deg == pytest.approx(40, abs=1e-6)
    assert line.right_deg == pytest.approx(33, abs=1e-6)
    auto = line_fit_aor(Profile(x, y), height_range=None)
    assert auto.left_deg == pytest.approx(40, abs=1e-6) and auto.right_deg == pytest.approx(33, abs=1e-6)


@pytest.mark.parametrize("x, y, match", [
    (np.arange(5.0), np.array([0, 1, 2, 1, 0.0]), "too short"),
    (np.linspace(0, 100, 50), np.full(50, 3.0), "flat"),
    (np.linspace(0, 100, 50), np.linspace(0, 50, 50), "both flanks"),
])
def test_unfittable_profiles_raise_input_error(x, y, match):
    with pytest.raises(InputError, match=match):
        gaussian_aor(Profile(x, y))


def test_profile_validation():
    with pytest.raises(InputError, match="increasing"):
        Profile(np.array([0.0, 2.0, 1.0]), np.zeros(3))
    with pytest.raises(InputError, match="NaN"):
        Profile(np.array([0.0, 1.0]), np.array([0.0, np.nan]))
    with pytest.raises(InputError, match="length"):
        Profile(np.arange(3.0), np.arange(4.0))
