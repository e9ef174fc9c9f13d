"""The cheap level's fit quality in the multi-fidelity report: leave-one-out predictions of a
GP in closed form (Rasmussen & Williams 2006 eq. 5.12) against refitting without each run,
the predicted R² by hand, and the table of runs without a response by heap shape."""

from __future__ import annotations

import numpy as np
import pytest

from demcal.calibrate.multifidelity import _gp, loo_predictions, predictive_r2
from demcal.calibrate.report_fidelity import shape_counts


def test_closed_form_leave_one_out_equals_refitting_without_each_run():
    from sklearn.gaussian_process import GaussianProcessRegressor

    rng = np.random.default_rng(3)
    X = rng.random((14, 3))
    y = 35 + 8 * np.sin(3 * X[:, 0]) + 4 * X[:, 1] * X[:, 2] + rng.normal(0, 0.4, len(X))
    gp = _gp(X, y, seed=0)
    mu, sd = loo_predictions(gp)
    m, s = float(gp._y_train_mean), float(gp._y_train_std)
    for i in range(len(X)):
        keep = np.arange(len(X)) != i
        # the same hyperparameters and the full data's scaling, run i left out
        g = GaussianProcessRegressor(kernel=gp.kernel_, optimizer=None, normalize_y=False,
                                     alpha=gp.alpha).fit(X[keep], (y[keep] - m) / s)
        mi, si = g.predict(X[i:i + 1], return_std=True)
        assert mu[i] == pytest.approx(mi[0] * s + m, abs=1e-6)
        assert sd[i] == pytest.approx(si[0] * s, rel=1e-5)
    assert predictive_r2(y, mu) > 0.8   # a smooth surface is predicted from its neighbours


def test_predictive_r2_by_hand():
    # residuals 0, 0, 0, -1 against a spread of 5 about the mean 2.5: 1 - 1/5
    assert predictive_r2([1, 2, 3, 4], [1, 2, 3, 5]) == pytest.approx(0.8)
    assert predictive_r2([1, 2, 3, 4], [2.5] * 4) == pytest.approx(0.0)   # the mean is no model
    assert np.isnan(predictive_r2([1, 2], [1, 2]))                      # too few runs
    assert np.isnan(predictive_r2([3, 3, 3], [3, 3, 3]))                 # no spread


def test_runs_without_a_response_are_counted_by_shape_per_level():
    runs = ([{"level": "quick", "response_deg": 40.0, "heap_shape": "heap"}] * 9
            + [{"level": "quick", "response_deg": None, "heap_shape": "tower"}] * 7
            + [{"level": "quick", "response_deg": None, "heap_shape": "dome"}] * 2
            + [{"level": "paper", "response_deg": 23.7, "heap_shape": "heap"},
               {"level": "paper", "response_deg": None, "heap_shape": "dome"},
               {"level": "paper", "response_deg": None, "heap_shape": None}])   # a failed run
    t = shape_counts(runs, ["quick", "paper"]).set_index("level")
    assert t.loc["quick"].to_dict() == {"runs": 18, "with a response": 9, "dome": 2, "failed": 0, "tower": 7}
    assert t.loc["paper"].to_dict() == {"runs": 3, "with a response": 1, "dome": 1, "failed": 1, "tower": 0}
    assert shape_counts(runs[:9], ["quick"]) is None
