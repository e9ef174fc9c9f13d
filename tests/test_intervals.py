"""The credible intervals' pieces against known answers (issue 21, item 5): the sampler on a
posterior with a closed form, the response surface's standard error against the scatter of
refits, and the Gaussian process's fast latent predictor against scikit-learn's."""

import math

import numpy as np
import pandas as pd
import pytest

from demcal.calibrate.verdict.intervals import (credible_intervals, gaussian_logpost, joint_spread, metropolis,
                                                rsm_predictor)


def test_metropolis_recovers_a_gaussian_posterior_interval():
    # response 10·u with target 5 and sd 0.5 (no surrogate error): u ~ N(0.5, 0.05²) in [0, 1]
    lp = gaussian_logpost(lambda U: (10.0 * U[:, :1], np.zeros((len(U), 1))), [5.0], [0.5])
    draws, acc = metropolis(lp, np.array([0.9]), 1, seed=3)
    assert 0.1 < acc < 0.7
    iv = credible_intervals(draws, ["u"], [0.0], [1.0])["u"]
    z = 1.6448536269514722
    assert iv["low"] == pytest.approx(0.5 - z * 0.05, abs=0.008)
    assert iv["high"] == pytest.approx(0.5 + z * 0.05, abs=0.008)
    assert iv["median"] == pytest.approx(0.5, abs=0.005)


def test_metropolis_in_two_dimensions_keeps_the_correlation_and_the_box():
    # one response u0 + u1 = 1 with sd 0.05: a ridge along u0 + u1 = 1 across the box
    lp = gaussian_logpost(lambda U: ((U[:, 0] + U[:, 1])[:, None], np.zeros((len(U), 1))), [1.0], [0.05])
    draws, _ = metropolis(lp, np.array([0.5, 0.5]), 2, seed=1)
    assert np.all((draws >= 0) & (draws <= 1))
    s = draws.sum(axis=1)
    assert abs(s.mean() - 1.0) < 0.01 and s.std() == pytest.approx(0.05, rel=0.2)
    # along the ridge the marginal is nearly uniform over [0, 1]: a wide interval
    iv = credible_intervals(draws, ["a", "b"], [0, 0], [1, 1])
    assert iv["a"]["high"] - iv["a"]["low"] > 0.7


def test_the_surface_standard_error_matches_the_scatter_of_refits():
    from demcal.doe import Factor, fit_response_surface

    fac = [Factor("A", 0.0, 1.0), Factor("B", 0.0, 1.0)]
    grid = np.array([(a, b) for a in (0, 0.5, 1) for b in (0, 0.5, 1)] + [(0.5, 0.5)] * 3, float)
    rng = np.random.default_rng(4)
    sigma = 0.7
    x0 = np.array([[0.8, 0.3]])
    preds, ses = [], []
    for _ in range(400):
        y = 10 + 3 * grid[:, 0] - 2 * grid[:, 1] ** 2 + grid[:, 0] * grid[:, 1] + sigma * rng.standard_normal(len(grid))
        df = pd.DataFrame({"A": grid[:, 0], "B": grid[:, 1], "y": y})
        r = fit_response_surface(df, "y", fac)
        mu, sd = rsm_predictor([r], [df])(x0)
        assert mu[0, 0] == pytest.approx(float(r.model.predict(x0)[0]), abs=1e-9)
        preds.append(mu[0, 0])
        ses.append(sd[0, 0] / r.s * sigma)     # the standard error at the true sigma
    assert np.std(preds, ddof=1) == pytest.approx(np.mean(ses), rel=0.1)


def test_the_fast_gp_predictor_is_scikit_learns():
    from demcal.calibrate.strategies.bayes import TargetGP

    rng = np.random.default_rng(0)
    X = rng.random((20, 3))
    y = 40 + 6 * X[:, 0] - 3 * X[:, 1] ** 2 + 0.1 * rng.standard_normal(20)
    g = TargetGP(X, y, 0)
    C = rng.random((50, 3))
    m1, s1 = g.predict(C)
    m2, s2 = g.latent_predictor()(C)
    np.testing.assert_allclose(m2, m1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(s2, s1, rtol=1e-7)
    assert math.isfinite(float(s2.min())) and s2.min() > 0


def test_joint_spread_against_hand_computed_boxes():
    """The box volume holding 90 % of the draws and the generalized sd, on draws whose
    answers are known: even over the box, over half of it, in one cell, in two."""
    rng = np.random.default_rng(0)
    lows, highs = [0.5, 0.1, 0.03], [0.9, 0.15, 0.06]
    span = np.subtract(highs, lows)
    U = rng.random((200_000, 3))
    even = joint_spread(lows + U * span, lows, highs)
    assert even["box_volume_fraction"] == pytest.approx(0.9, abs=0.02)   # fullest first: ≤ 0.9
    assert even["generalized_sd"] == pytest.approx(1 / math.sqrt(12), rel=0.01)
    assert even["even_reference"] == pytest.approx(even["box_volume_fraction"], abs=0.01)
    few = joint_spread(lows + U[:4800] * span, lows, highs)   # ~5 draws a cell: full by chance
    assert 0.7 < few["even_reference"] < 0.85
    assert few["box_volume_fraction"] == pytest.approx(few["even_reference"], abs=0.03)
    half = U.copy()
    half[:, 1] *= 0.5                                  # μr in the lower half only
    h = joint_spread(lows + half * span, lows, highs)
    assert h["box_volume_fraction"] == pytest.approx(0.45, abs=0.01)
    # sd of the squeezed factor halves: det^(1/6) falls by 2^(1/3)
    assert h["generalized_sd"] == pytest.approx(even["generalized_sd"] / 2 ** (1 / 3), rel=0.01)
    one = lows + (0.33 + 0.05 * rng.random((1000, 3))) * span   # all in cell (3, 3, 3)
    assert joint_spread(one, lows, highs)["box_volume_fraction"] == pytest.approx(1e-3)
    two = np.vstack([one, one + 0.5 * span])                     # and in cell (8, 8, 8)
    assert joint_spread(two, lows, highs)["box_volume_fraction"] == pytest.approx(2e-3)
    assert math.isnan(joint_spread(one[:1], lows, highs)["generalized_sd"])
