"""Screening and response-surface analysis against independently hand-computed values
(normal equations with numpy.linalg, sums of squares and F tests written out here)."""

import json
from itertools import combinations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from demcal.doe import (Factor, ResponseModel, analyze_screening, box_behnken, fit_response_surface,
                        lenth_pse, pb_matrix, plackett_burman)
from demcal.errors import InputError

RNG = np.random.default_rng(20180401)


# ---------------------------------------------------------------- hand computations


def normal_equations(X, y):
    """b = (XᵀX)⁻¹ Xᵀy, residual SS, and (XᵀX)⁻¹, by numpy.linalg only."""
    xtx_inv = np.linalg.inv(X.T @ X)
    b = xtx_inv @ (X.T @ y)
    e = y - X @ b
    return b, float(e @ e), xtx_inv


def quad_columns(c):
    """Full quadratic in coded units, in the order: 1, linear, squares, interactions."""
    n, k = c.shape
    cols = [np.ones(n)] + [c[:, i] for i in range(k)] + [c[:, i] ** 2 for i in range(k)]
    cols += [c[:, i] * c[:, j] for i, j in combinations(range(k), 2)]
    return np.column_stack(cols)


# ---------------------------------------------------------------- screening


def test_pb_effects_se_t_p_match_hand_computation():
    fs = [Factor(n, lo, hi) for n, lo, hi in
          [("A", 0.2, 1.2), ("B", 0.02, 0.2), ("C", 0.0, 1.5), ("D", 1000, 2000), ("E", 0.25, 0.4),
           ("F", 0.15, 0.75), ("G", 0.3, 0.8)]]
    df = plackett_burman(fs, 12)  # 7 factors, 4 dummy columns -> 4 error df
    c = pb_matrix(12)[:, :7]
    y = 30 + 4 * c[:, 0] + 2.5 * c[:, 1] - 1.2 * c[:, 2] + RNG.normal(0, 0.5, 12)
    df["aor"] = y
    res = analyze_screening(df, "aor", fs)

    X = np.column_stack([np.ones(12), c])
    b, rss, xtx_inv = normal_equations(X, y)
    mse = rss / (12 - 8)
    se = np.sqrt(mse * np.diag(xtx_inv))
    for j, f in enumerate(fs):
        effect = y[c[:, j] > 0].mean() - y[c[:, j] < 0].mean()
        assert res.effects[f.name] == pytest.approx(effect, abs=1e-10)
        assert res.coefficients[f.name] == pytest.approx(b[j + 1], abs=1e-10)
        assert res.std_errors[f.name] == pytest.approx(se[j + 1], rel=1e-10)
        t = b[j + 1] / se[j + 1]
        assert res.t_values[f.name] == pytest.approx(t, rel=1e-10)
        assert res.p_values[f.name] == pytest.approx(2 * stats.t.sf(abs(t), 4), rel=1e-8)
        # contribution: SS of the factor (12 b²) over the total SS
        assert res.contributions[f.name] == pytest.approx(100 * 12 * b[j + 1] ** 2 / ((y - y.mean()) ** 2).sum(),
                                                          rel=1e-9)
    assert res.method == "ols" and res.df_error == 4
    assert res.critical_t == pytest.approx(stats.t.ppf(0.975, 4))
    assert res.significant[:2] == ["A", "B"]
    assert res.ranking[0] == "A"
    assert set(res.significant) == {f for f in res.ranking if res.p_values[f] < 0.05}


def test_lenth_pse_by_hand_and_saturated_design():
    # |c| = 10, 8, 1, .5, .3, .2, .1: s0 = 1.5*0.5 = 0.75; keep |c| < 1.875 -> median 0.3 -> PSE 0.45
    assert lenth_pse([10, -8, 1, -0.5, 0.3, 0.2, -0.1]) == pytest.approx(0.45)
    fs = [Factor(n, 0, 1) for n in "ABCDEFG"]
    df = plackett_burman(fs, 8)  # saturated: no error df
    c = pb_matrix(8)
    y = 5 + 3 * c[:, 0] - 2 * c[:, 3] + RNG.normal(0, 0.1, 8)
    df["y"] = y
    res = analyze_screening(df, "y", fs)
    assert res.method == "lenth"
    effects = np.array([y[c[:, j] > 0].mean() - y[c[:, j] < 0].mean() for j in range(7)])
    a = np.abs(effects)
    s0 = 1.5 * np.median(a)
    pse = 1.5 * np.median(a[a < 2.5 * s0])
    assert res.pse == pytest.approx(pse, rel=1e-12)
    assert res.df_error == pytest.approx(7 / 3)
    for j, n in enumerate("ABCDEFG"):
        assert res.p_values[n] == pytest.approx(2 * stats.t.sf(abs(effects[j] / pse), 7 / 3), rel=1e-9)
    assert res.significant == ["A", "D"]
    assert "Lenth" in res.notes[0]


def test_curvature_from_centre_points():
    fs = [Factor(n, -1, 1) for n in "ABC"]
    df = plackett_burman(fs, 8, center_points=4)
    c = df[["A", "B", "C"]].to_numpy()
    # a pure quadratic: factorial points 1 higher than the centre
    y = 10 + c[:, 0] + (c ** 2).sum(axis=1) / 3 + RNG.normal(0, 0.01, len(df))
    df["y"] = y
    res = analyze_screening(df, "y", fs)
    centre = (np.abs(c).sum(axis=1) == 0)
    assert res.coefficients["Ct Pt"] == pytest.approx(y[centre].mean() - y[~centre].mean(), abs=1e-10)
    assert res.curvature_p < 1e-6
    assert res.effects["A"] == pytest.approx(2.0, abs=0.05)


# ---------------------------------------------------------------- response surface


@pytest.fixture
def bbd_noisy():
    fs = [Factor("A", 0.2, 1.2), Factor("B", 0.02, 0.2), Factor("C", 0.0, 1.5)]
    df = box_behnken(fs, 5)
    A, B, C = df.A.to_numpy(), df.B.to_numpy(), df.C.to_numpy()
    # the study's eq. (8) plus noise (standing in for packing seeds)
    y = (10.39 + 3.66 * A + 115.01 * B + 30.447 * C - 6.34 * A**2 - 56.31 * B**2 - 3.477 * C**2
         + 2.17 * A * B + 1.632 * A * C - 22.25 * B * C) + RNG.normal(0, 0.4, len(df))
    df["aor"] = y
    return fs, df


def test_bbd_coefficients_anova_r2_lack_of_fit_match_hand_computation(bbd_noisy):
    fs, df = bbd_noisy
    res = fit_response_surface(df, "aor", fs)
    y = df.aor.to_numpy()
    c = np.column_stack([f.to_coded(df[f.name]) for f in fs])
    X = quad_columns(c)
    b, rss, xtx_inv = normal_equations(X, y)
    n, p = X.shape
    names = ["Intercept", "A", "B", "C", "A^2", "B^2", "C^2", "A*B", "A*C", "B*C"]
    got = np.array([res.model.coded_coefficients[t] for t in names])
    np.testing.assert_allclose(got, b, rtol=0, atol=1e-8)
    # actual-unit coefficients: the same normal equations on the uncoded columns
    Xa = quad_columns(df[["A", "B", "C"]].to_numpy())
    ba, *_ = normal_equations(Xa, y)
    np.testing.assert_allclose([res.model.coefficients[t] for t in names], ba, rtol=1e-8, atol=1e-8)

    sst = float(((y - y.mean()) ** 2).sum())
    mse = rss / (n - p)
    anova = res.anova.set_index("source")
    assert anova.loc["Error", "ss"] == pytest.approx(rss, rel=1e-10)
    assert anova.loc["Model", "ss"] == pytest.approx(sst - rss, rel=1e-10)
    assert anova.loc["Total", "ss"] == pytest.approx(sst, rel=1e-10)
    # adjusted SS of a group: the rise in residual SS when the group is dropped
    for group, cols in [("Linear", [1, 2, 3]), ("Square", [4, 5, 6]), ("2-Way Interaction", [7, 8, 9]),
                        ("B^2", [5]), ("A*C", [8])]:
        keep = [j for j in range(p) if j not in cols]
        _, rss_red, _ = normal_equations(X[:, keep], y)
        ss = rss_red - rss
        assert anova.loc[group, "ss"] == pytest.approx(ss, rel=1e-9)
        f = (ss / len(cols)) / mse
        assert anova.loc[group, "f"] == pytest.approx(f, rel=1e-9)
        assert anova.loc[group, "p"] == pytest.approx(stats.f.sf(f, len(cols), n - p), rel=1e-7)
    # pure error from the 5 centre points; lack of fit = the rest of the residual
    centre = y[(np.abs(c).sum(axis=1) == 0)]
    ss_pe = float(((centre - centre.mean()) ** 2).sum())
    df_pe = 4
    df_lof = n - p - df_pe
    f_lof = ((rss - ss_pe) / df_lof) / (ss_pe / df_pe)
    assert anova.loc["Pure Error", "ss"] == pytest.approx(ss_pe, rel=1e-10)
    assert anova.loc["Lack-of-Fit", "ss"] == pytest.approx(rss - ss_pe, rel=1e-9)
    assert anova.loc["Lack-of-Fit", "f"] == pytest.approx(f_lof, rel=1e-9)
    assert res.lack_of_fit_p == pytest.approx(stats.f.sf(f_lof, df_lof, df_pe), rel=1e-8)
    # R², adjusted, predicted (PRESS with the hat matrix from a QR factorisation)
    assert res.r_squared == pytest.approx(1 - rss / sst, rel=1e-12)
    assert res.adj_r_squared == pytest.approx(1 - (rss / (n - p)) / (sst / (n - 1)), rel=1e-12)
    Q, _ = np.linalg.qr(X)
    h = (Q**2).sum(axis=1)
    e = y - X @ b
    press = ((e / (1 - h)) ** 2).sum()
    assert res.pred_r_squared == pytest.approx(1 - press / sst, rel=1e-10)
    assert res.cv_percent == pytest.approx(100 * np.sqrt(mse) / y.mean(), rel=1e-10)
    # coded-coefficient standard errors
    se = np.sqrt(mse * np.diag(xtx_inv))
    np.testing.assert_allclose(res.coded_table.se, se, rtol=1e-9)


def test_known_quadratic_is_recovered_exactly_and_lack_of_fit_not_estimable():
    fs = [Factor("mu_s", 0.2, 1.2), Factor("mu_r", 0.02, 0.2), Factor("gamma", 0.0, 1.5)]
    df = box_behnken(fs, 3)
    truth = {"Intercept": 12.0, "mu_s": 4.0, "mu_r": 100.0, "gamma": 25.0, "mu_s^2": -5.0, "mu_r^2": -60.0,
             "gamma^2": -3.0, "mu_s*mu_r": 2.0, "mu_s*gamma": 1.5, "mu_r*gamma": -20.0}
    a, b, g = df.mu_s, df.mu_r, df.gamma
    df["aor"] = (12 + 4 * a + 100 * b + 25 * g - 5 * a**2 - 60 * b**2 - 3 * g**2 + 2 * a * b + 1.5 * a * g
                 - 20 * b * g)
    res = fit_response_surface(df, "aor", fs)
    for t, v in truth.items():
        assert res.model.coefficients[t] == pytest.approx(v, abs=1e-8)
    assert res.r_squared == pytest.approx(1.0)
    # deterministic replicates: identical centre points -> pure error zero -> not estimable
    assert res.lack_of_fit_p is None
    assert "not estimable" in res.lack_of_fit_note
    pts = pd.DataFrame({"mu_s": [0.33, 1.1], "mu_r": [0.05, 0.17], "gamma": [1.2, 0.1]})
    expect = [sum(v * np.prod([pts.loc[i, n.split("^")[0]] ** (2 if "^" in n else 1) for n in t.split("*")])
                  if t != "Intercept" else v for t, v in truth.items()) for i in range(2)]
    np.testing.assert_allclose(res.model.predict(pts), expect, rtol=1e-10)


def test_no_replicates_lack_of_fit_not_estimable(bbd_noisy):
    fs, df = bbd_noisy
    res = fit_response_surface(df.iloc[:-4], "aor", fs)  # one centre point left
    assert res.lack_of_fit_p is None and "no replicated points" in res.lack_of_fit_note
    assert "Lack-of-Fit" not in set(res.anova.source)


def test_backward_reduction_keeps_hierarchy():
    fs = [Factor("A", -1, 1), Factor("B", -1, 1), Factor("C", -1, 1)]
    df = box_behnken(fs, 4)
    c = df[["A", "B", "C"]].to_numpy()
    # no B, no C^2, no interaction with B; A^2 large; C small but kept by hierarchy? (C present here)
    df["y"] = 5 + 2 * c[:, 0] + 1.5 * c[:, 2] + 3 * c[:, 0] ** 2 + 1.0 * c[:, 0] * c[:, 2] + RNG.normal(0, 0.05, len(df))
    res = fit_response_surface(df, "y", fs, reduce=True)
    assert set(res.model.terms) == {"A", "C", "A^2", "A*C"}
    assert set(res.removed_terms) == {"B", "B^2", "C^2", "A*B", "B*C"}
    # hierarchy: a linear term is never dropped while a higher term containing it remains
    df["y2"] = 5 + 3 * c[:, 0] ** 2 + RNG.normal(0, 0.05, len(df))
    res2 = fit_response_surface(df, "y2", fs, reduce=True)
    assert "A^2" in res2.model.terms and "A" in res2.model.terms


def test_model_json_round_trip(tmp_path, bbd_noisy):
    fs, df = bbd_noisy
    res = fit_response_surface(df, "aor", fs)
    path = tmp_path / "m.json"
    res.model.save(path)
    d = json.loads(path.read_text())
    assert d["terms"][:3] == ["A", "B", "C"] and "A*B" in d["coefficients"]
    m2 = ResponseModel.load(path)
    np.testing.assert_allclose(m2.predict(df), res.fitted, rtol=1e-12)
    # the actual-unit coefficients predict the same values
    coef = res.model.coefficients
    A, B, C = df.A, df.B, df.C
    by_hand = (coef["Intercept"] + coef["A"] * A + coef["B"] * B + coef["C"] * C + coef["A^2"] * A**2
               + coef["B^2"] * B**2 + coef["C^2"] * C**2 + coef["A*B"] * A * B + coef["A*C"] * A * C
               + coef["B*C"] * B * C)
    np.testing.assert_allclose(by_hand, res.fitted, rtol=1e-10)


def test_result_dicts_have_the_contract_keys(bbd_noisy):
    fs, df = bbd_noisy
    d = fit_response_surface(df, "aor", fs).to_dict()
    for k in ("coefficients", "r_squared", "adj_r_squared", "pred_r_squared", "lack_of_fit_p", "anova"):
        assert k in d
    assert {"Intercept", "A", "A^2", "A*B"} <= set(d["coefficients"])
    json.dumps(d, allow_nan=False)
    s = analyze_screening(df[df.point_type == 1], "aor", fs).to_dict()
    for k in ("effects", "p_values", "significant"):
        assert k in s
    json.dumps(s, allow_nan=False)


# ---------------------------------------------------------------- bad input


def test_bad_tables_give_one_line_errors(bbd_noisy):
    fs, df = bbd_noisy
    with pytest.raises(InputError, match="missing factor column.*B"):
        fit_response_surface(df.drop(columns="B"), "aor", fs)
    with pytest.raises(InputError, match="fewer than the 10 terms"):
        fit_response_surface(df.iloc[:8], "aor", fs)
    const = df.copy()
    const["C"] = 0.75
    with pytest.raises(InputError, match="'C' is constant"):
        fit_response_surface(const, "aor", ["A", "B", "C"])
    bad = df.astype({"B": object})
    bad.loc[3, "B"] = "abc"
    with pytest.raises(InputError, match="non-numeric cell 'abc' in data row 4"):
        fit_response_surface(bad, "aor", fs)
    with pytest.raises(InputError, match="response column 'angle'"):
        fit_response_surface(df, "angle", fs)
    miss = df.copy()
    miss.loc[2, "aor"] = np.nan
    with pytest.raises(InputError, match="empty cell"):
        analyze_screening(miss, "aor", fs)
    # a two-level design (with centre points) cannot separate the squares: the aliased term is named
    pb = plackett_burman(fs, 12, center_points=2)
    pb["aor"] = RNG.normal(size=14)
    with pytest.raises(InputError, match="term 'B\\^2' is aliased"):
        fit_response_surface(pb, "aor", fs)
    for e in ("missing factor", "fewer than"):
        try:
            fit_response_surface(df.drop(columns="B") if e == "missing factor" else df.iloc[:8], "aor", fs)
        except InputError as exc:
            assert "\n" not in str(exc)


def test_factor_inference_refuses_a_response_like_column(bbd_noisy):
    fs, df = bbd_noisy
    df = df.assign(other=RNG.normal(size=len(df)))
    with pytest.raises(InputError, match="does not look like a design factor"):
        fit_response_surface(df, "aor")
    res = fit_response_surface(df, "aor", ["A", "B", "C"])  # named explicitly: the data's range is the box
    assert [f.low for f in res.model.factors] == [0.2, 0.02, 0.0]


# ---------------------------------------------------------------- a published example

# Myers & Montgomery, Response Surface Methodology, 2nd ed. (2002), Example 7.5 (p. 347):
# viscosity of a resin in a 3-factor Box-Behnken design, as reproduced in ReliaWiki's
# "Box Behnken RSM" DOE++ reference example. Coded standard order A, B, C, then y.
MM_RUNS = [(-1, -1, 0, 53), (1, -1, 0, 58), (-1, 1, 0, 59), (1, 1, 0, 56), (-1, 0, -1, 64), (1, 0, -1, 45),
           (-1, 0, 1, 35), (1, 0, 1, 60), (0, -1, -1, 59), (0, 1, -1, 64), (0, -1, 1, 53), (0, 1, 1, 65),
           (0, 0, 0, 65), (0, 0, 0, 59), (0, 0, 0, 62)]
# published partial SS, F and p (rounded as printed)
MM_ANOVA = {"Model": (882.48, 9.57, 0.0114), "Temp": (8.0, 0.78, 0.4174), "Agitation": (55.12, 5.38, 0.0681),
            "Rate": (45.13, 4.40, 0.09), "Temp^2": (200.83, 19.59, 0.0069), "Agitation^2": (12.98, 1.27, 0.3115),
            "Rate^2": (48.52, 4.73, 0.0816), "Temp*Agitation": (16.0, 1.56, 0.2668),
            "Temp*Rate": (484.0, 47.22, 0.001), "Lack-of-Fit": (33.25, 1.23, 0.4774)}
# published equation in actual units
MM_ACTUAL = {"Intercept": -58.875, "Temp": 2.65, "Agitation": -0.65, "Rate": -11.125, "Temp^2": -0.0118,
             "Agitation^2": 0.3, "Rate^2": -0.145, "Temp*Agitation": -0.032, "Temp*Rate": 0.088,
             "Agitation*Rate": 0.14}


def test_myers_montgomery_example_7_5():
    fs = [Factor("Temp", 150, 200), Factor("Agitation", 5, 10), Factor("Rate", 15, 25)]
    runs = np.array(MM_RUNS, dtype=float)
    df = pd.DataFrame({f.name: f.to_actual(runs[:, j]) for j, f in enumerate(fs)} | {"viscosity": runs[:, 3]})
    res = fit_response_surface(df, "viscosity", fs)
    anova = res.anova.set_index("source")
    for src, (ss, f, p) in MM_ANOVA.items():
        assert anova.loc[src, "ss"] == pytest.approx(ss, abs=0.006)
        assert anova.loc[src, "f"] == pytest.approx(f, abs=0.006)
        assert anova.loc[src, "p"] == pytest.approx(p, abs=0.0006)
    assert anova.loc["Agitation*Rate", "ss"] == pytest.approx(12.25, abs=1e-9)
    # printed F = 1.22 for BC is a misprint: 12.25 / 10.25 = 1.195, whose p is the printed 0.3241
    assert anova.loc["Agitation*Rate", "p"] == pytest.approx(0.3241, abs=0.0001)
    assert anova.loc["Error", "ss"] == pytest.approx(51.25, abs=0.006)
    assert anova.loc["Pure Error", "ss"] == pytest.approx(18.0, abs=1e-9)
    assert anova.loc["Total", "ss"] == pytest.approx(933.73, abs=0.006)
    assert res.lack_of_fit_p == pytest.approx(0.4774, abs=0.0006)
    for term, v in MM_ACTUAL.items():  # the printed values are exact decimals
        assert res.model.coefficients[term] == pytest.approx(v, rel=1e-9)


def test_lenth_on_request_uses_the_dummy_contrasts():
    fs = [Factor(n, 0, 1) for n in "ABC"]
    df = plackett_burman(fs, 8)  # 4 dummy columns
    m = pb_matrix(8)
    y = 2 + 1.5 * m[:, 0] + RNG.normal(0, 0.1, 8)
    df["y"] = y
    res = analyze_screening(df, "y", fs, method="lenth")
    contrasts = [y[m[:, j] > 0].mean() - y[m[:, j] < 0].mean() for j in range(7)]
    assert res.pse == pytest.approx(lenth_pse(contrasts), rel=1e-12)
    assert res.df_error == pytest.approx(7 / 3)
    assert res.significant == ["A"]
