"""AoR–moisture models against independent computations (numpy normal equations,
statsmodels' OLS prediction intervals, a direct RSS minimisation)."""

import math
from pathlib import Path

import numpy as np
import pytest
import statsmodels.api as sm
from scipy import optimize as sopt
from scipy import stats

from demcal.errors import InputError
from demcal.moisture import (analysis_from_json, analysis_to_json, fit_model, fit_moisture, predict_aor,
                             read_moisture_table)

EX = Path(__file__).resolve().parents[1] / "examples"

RNG = np.random.default_rng(49)
CM = np.repeat(np.linspace(0.15, 0.6, 7), 3)


def test_linear_fit_matches_normal_equations_and_statsmodels():
    y = 19.848 * CM + 30.809 + RNG.normal(0, 0.5, CM.size)
    fit = fit_model(CM, y, "linear")
    X = np.column_stack([CM, np.ones_like(CM)])
    b = np.linalg.solve(X.T @ X, X.T @ y)
    e = y - X @ b
    rss = float(e @ e)
    n = CM.size
    s2 = rss / (n - 2)
    se = np.sqrt(s2 * np.diag(np.linalg.inv(X.T @ X)))
    assert fit.params["a"] == pytest.approx(b[0], rel=1e-12)
    assert fit.params["b"] == pytest.approx(b[1], rel=1e-12)
    assert fit.std_errors["a"] == pytest.approx(se[0], rel=1e-10)
    assert fit.std_errors["b"] == pytest.approx(se[1], rel=1e-10)
    assert fit.r_squared == pytest.approx(1 - rss / ((y - y.mean()) ** 2).sum(), rel=1e-12)
    assert fit.rmse == pytest.approx(math.sqrt(rss / n), rel=1e-12)
    ols = sm.OLS(y, sm.add_constant(CM)).fit()
    assert fit.aic == pytest.approx(-2 * ols.llf + 2 * 3, rel=1e-10)  # a, b and sigma
    # 95 % prediction and confidence intervals as statsmodels computes them
    x0 = np.array([0.1, 0.42, 0.7])
    frame = ols.get_prediction(sm.add_constant(x0, has_constant="add")).summary_frame(alpha=0.05)
    lo, hi = fit.interval(x0, 0.95)
    np.testing.assert_allclose(lo, frame.obs_ci_lower, rtol=1e-10)
    np.testing.assert_allclose(hi, frame.obs_ci_upper, rtol=1e-10)
    lo, hi = fit.interval(x0, 0.95, kind="confidence")
    np.testing.assert_allclose(lo, frame.mean_ci_lower, rtol=1e-10)


def test_exponential_fit_exact_and_noisy():
    exact = fit_model(CM, 31.1 * np.exp(0.528 * CM), "exponential")
    assert exact.params["a"] == pytest.approx(31.1, rel=1e-9)
    assert exact.params["b"] == pytest.approx(0.528, rel=1e-9)
    y = 31.1 * np.exp(0.528 * CM) + RNG.normal(0, 0.4, CM.size)
    fit = fit_model(CM, y, "exponential")

    def rss(p):
        return float(((y - p[0] * np.exp(p[1] * CM)) ** 2).sum())

    ref = sopt.minimize(rss, [30.0, 0.5], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14,
                                                                          "maxiter": 20000})
    assert fit.params["a"] == pytest.approx(ref.x[0], rel=1e-6)
    assert fit.params["b"] == pytest.approx(ref.x[1], rel=1e-5)
    # standard errors from s² (JᵀJ)⁻¹ at the optimum, written out
    a, b = ref.x
    J = np.column_stack([np.exp(b * CM), a * CM * np.exp(b * CM)])
    se = np.sqrt(rss(ref.x) / (CM.size - 2) * np.diag(np.linalg.inv(J.T @ J)))
    assert fit.std_errors["a"] == pytest.approx(se[0], rel=1e-4)
    assert fit.std_errors["b"] == pytest.approx(se[1], rel=1e-4)
    # first-order prediction interval at 0.3
    g = np.array([np.exp(b * 0.3), a * 0.3 * np.exp(b * 0.3)])
    half = stats.t.ppf(0.975, CM.size - 2) * math.sqrt(rss(ref.x) / (CM.size - 2) * (1 + g @ np.linalg.inv(J.T @ J) @ g))
    lo, hi = fit.interval(0.3)
    assert hi[0] - lo[0] == pytest.approx(2 * half, rel=1e-4)


def test_aic_picks_the_generating_model():
    x = np.linspace(0.0, 0.8, 15)   # moisture fractions; AoR 10-74°
    y_exp = 10 * np.exp(2.5 * x) + RNG.normal(0, 0.2, x.size)
    assert fit_moisture(x, y_exp).best == "exponential"
    y_lin = 50 * x + 20 + RNG.normal(0, 0.2, x.size)
    assert fit_moisture(x, y_lin).best == "linear"
    three = fit_moisture(x, y_exp, models=("linear", "exponential", "exponential_offset"))
    assert set(three.fits) == {"linear", "exponential", "exponential_offset"}


def test_prediction_json_round_trip_and_extrapolation_flag():
    y = 31.1 * np.exp(0.528 * CM) + RNG.normal(0, 0.4, CM.size)
    an = fit_moisture(CM, y)
    p = predict_aor(an, 0.4)
    assert p.model == an.best and p.lower_deg < p.aor_deg < p.upper_deg and not p.extrapolated
    an2 = analysis_from_json(analysis_to_json(an))
    p2 = predict_aor(an2, 0.4)
    assert p2.aor_deg == pytest.approx(p.aor_deg, rel=1e-14)
    assert p2.upper_deg == pytest.approx(p.upper_deg, rel=1e-14)
    assert predict_aor(an, 0.9).extrapolated
    assert predict_aor(an, 0.4, model="linear").model == "linear"


def test_bad_moisture_data(tmp_path):
    with pytest.raises(InputError, match="at least 3 points, got 2"):
        fit_moisture([0.1, 0.2], [30, 31])
    with pytest.raises(InputError, match="all moisture values are equal"):
        fit_moisture([0.2, 0.2, 0.2], [30, 31, 32])
    with pytest.raises(InputError, match="all AoR values are equal"):
        fit_moisture([0.1, 0.2, 0.3], [30, 30, 30])
    with pytest.raises(InputError, match="at least 5 points"):
        fit_model(CM[:4], CM[:4] + 30, "exponential_offset")
    with pytest.raises(InputError, match=r"angle of repose -1° is outside \(0, 90\)"):
        fit_model([0.1, 0.2, 0.3], [-1, 2, 3], "exponential")
    p = tmp_path / "m.csv"
    p.write_text("moisture,aor_deg\n0.1,30\n0.2,abc\n0.3,33\n")
    with pytest.raises(InputError, match="non-numeric cell 'abc' in data row 2"):
        read_moisture_table(p)
    p.write_text("water,angle_x\n0.1,30\n")
    with pytest.raises(InputError, match="no moisture column"):
        read_moisture_table(p)


def test_example_data_reads_and_fits():
    cm, aor, mc, ac = read_moisture_table(str(EX / "moisture.csv"))
    assert (mc, ac) == ("moisture", "aor_deg") and cm.size >= 10
    an = fit_moisture(cm, aor)
    assert an.fits["linear"].r_squared > 0.9
