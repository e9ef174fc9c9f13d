"""Desirability optimizer: hand-computed desirabilities, targets hit, out-of-range targets,
several responses, the family of solutions."""

import numpy as np
import pytest

from demcal.doe import Factor, Goal, ResponseModel, box_behnken, desirability, fit_response_surface, optimize
from demcal.errors import InputError

FS = [Factor("mu_s", 0.2, 1.2), Factor("mu_r", 0.02, 0.2), Factor("gamma", 0.0, 1.5, unit="J/m^2")]


def known_quadratic(a, b, g):
    return 12 + 4 * a + 100 * b + 25 * g - 5 * a**2 - 60 * b**2 - 3 * g**2 + 2 * a * b + 1.5 * a * g - 20 * b * g


@pytest.fixture(scope="module")
def fitted():
    df = box_behnken(FS, 3)
    df["aor"] = known_quadratic(df.mu_s, df.mu_r, df.gamma)
    return fit_response_surface(df, "aor", FS).model


def test_desirability_by_hand():
    g = Goal("y", "target", target=10.0, lower=6.0, upper=20.0, weight=2.0, weight_upper=0.5)
    y = np.array([5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 21.0])
    expect = [0, 0, ((8 - 6) / 4) ** 2, 1, ((20 - 15) / 10) ** 0.5, 0, 0]
    np.testing.assert_allclose(desirability(y, g), expect)
    mx = Goal("y", "maximize", lower=0.0, upper=4.0)
    np.testing.assert_allclose(desirability([-1, 1, 4, 5], mx), [0, 0.25, 1, 1])
    mn = Goal("y", "minimize", lower=0.0, upper=4.0, weight=3)
    np.testing.assert_allclose(desirability([-1, 2, 4, 5], mn), [1, 0.125, 0, 0])


def test_target_inside_the_box_is_hit_to_0_01(fitted):
    for target in (30.0, 43.05, 36.38):
        res = optimize(fitted, target, seed=1, n_starts=12, family=False)
        assert not res.warnings
        assert len(res.solutions) >= 3  # one response, three factors: many distinct solutions
        for s in res.solutions:
            truth = known_quadratic(s.factors["mu_s"], s.factors["mu_r"], s.factors["gamma"])
            assert abs(truth - target) < 0.01
            assert s.predicted["aor"] == pytest.approx(target, abs=0.01)
            for f in FS:
                assert f.low - 1e-12 <= s.factors[f.name] <= f.high + 1e-12
        pts = np.array([[s.coded[f.name] for f in FS] for s in res.solutions])
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        assert np.all(d[np.triu_indices(len(pts), 1)] >= 0.25)  # distinct
        assert any("cannot pin down" in n for n in res.notes)


def test_family_of_solutions_is_exact(fitted):
    res = optimize(fitted, 40.0, sweep="mu_s", family_points=6, n_starts=6)
    fam = res.family
    assert fam.sweep == "mu_s" and len(fam.points) == 6
    np.testing.assert_allclose([p["mu_s"] for p in fam.points], np.linspace(0.2, 1.2, 6))
    for p in fam.points:
        assert known_quadratic(p["mu_s"], p["mu_r"], p["gamma"]) == pytest.approx(40.0, abs=1e-5)
    assert "2-dimensional" in fam.note


def test_family_two_factors_is_the_solution_curve():
    # y = 3 + x1 + x2 (coded = actual on [-1, 1]); target 3: the curve x2 = -x1
    fs = [Factor("x1", -1, 1), Factor("x2", -1, 1)]
    m = ResponseModel("y", fs, ["x1", "x2"], {"Intercept": 3.0, "x1": 1.0, "x2": 1.0})
    res = optimize(m, 3.0, sweep="x1", family_points=5)
    np.testing.assert_allclose([p["x2"] for p in res.family.points], [1, 0.5, 0, -0.5, -1], atol=1e-7)


def test_target_outside_reachable_range_warns_and_gives_the_closest(fitted):
    # reachable maximum of the known quadratic over the box, by brute force on a fine grid
    g = np.meshgrid(np.linspace(0.2, 1.2, 81), np.linspace(0.02, 0.2, 81), np.linspace(0, 1.5, 81), indexing="ij")
    vals = known_quadratic(*g)
    ymax, ymin = float(vals.max()), float(vals.min())
    res = optimize(fitted, ymax + 20, n_starts=12, family=False)
    assert len(res.warnings) == 1 and "outside the reachable range" in res.warnings[0]
    assert res.best.predicted["aor"] == pytest.approx(ymax, abs=1e-3)
    assert res.reachable["aor"][1] == pytest.approx(ymax, abs=1e-3)
    res = optimize(fitted, ymin - 5, n_starts=12, family=False)
    assert res.best.predicted["aor"] == pytest.approx(ymin, abs=1e-3)
    assert res.best.desirability < 1
    # maximize / minimize reach the grid's extremes (within the grid's own resolution)
    res = optimize(fitted, Goal("aor", "maximize"), n_starts=8)
    assert ymax - 1e-9 <= res.best.predicted["aor"] <= ymax + 1e-2
    assert not res.warnings and not res.notes and res.family is None
    res = optimize(fitted, Goal("aor", "minimize"), n_starts=8)
    assert ymin - 1e-2 <= res.best.predicted["aor"] <= ymin + 1e-9


def test_several_responses_and_composite_desirability():
    fs = [Factor("x1", -1, 1), Factor("x2", -1, 1)]
    m1 = ResponseModel("y1", fs, ["x1", "x2"], {"Intercept": 0.0, "x1": 1.0, "x2": 1.0})      # target 0
    m2 = ResponseModel("y2", fs, ["x1", "x2"], {"Intercept": 0.0, "x1": 1.0, "x2": -1.0})     # maximize
    goals = [Goal("y1", "target", target=0.0), Goal("y2", "maximize", importance=2.0)]
    res = optimize([m1, m2], goals, family=False)
    b = res.best
    # on x1 + x2 = 0, y2 = 2 x1 is largest at x1 = 1, x2 = -1: both desirabilities 1
    assert b.factors["x1"] == pytest.approx(1.0, abs=1e-4)
    assert b.factors["x2"] == pytest.approx(-1.0, abs=1e-4)
    assert b.desirability == pytest.approx(1.0, abs=1e-4)
    # composite by hand at another point: d1 = 1 - |y1|/2, d2 = (y2 + 2)/4, D = (d1 d2^2)^(1/3)
    s = res.solutions[-1]
    y1, y2 = s.predicted["y1"], s.predicted["y2"]
    d1 = 1 - abs(y1) / 2
    d2 = (y2 + 2) / 4
    assert s.desirability == pytest.approx((d1 * d2**2) ** (1 / 3), rel=1e-6)


def test_fixed_factors_and_bad_goals(fitted):
    res = optimize(fitted, 40.0, fixed={"mu_s": 1.0, "gamma": 0.8})
    s = res.best
    assert s.factors["mu_s"] == 1.0 and s.factors["gamma"] == pytest.approx(0.8)
    assert known_quadratic(1.0, s.factors["mu_r"], 0.8) == pytest.approx(40.0, abs=0.01)
    assert res.family is None
    with pytest.raises(InputError, match="outside the factor box"):
        optimize(fitted, 40.0, fixed={"mu_s": 3.0})
    with pytest.raises(InputError, match="no model of that response"):
        optimize(fitted, {"height": 3.0})
    with pytest.raises(InputError, match="needs a target"):
        Goal("aor", "target")
    with pytest.raises(InputError, match="goal must be"):
        Goal("aor", "hit", target=1.0)
