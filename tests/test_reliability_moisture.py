"""Issue 13, moisture: fractions in [0, 1], AoR in (0, 90), percent-for-fraction mix-ups."""

from pathlib import Path

import numpy as np
import pytest

from demcal.errors import InputError
from demcal.moisture import check_moisture, fit_moisture
from reliability_helpers import user_error

EX = Path(__file__).resolve().parents[1] / "examples"
CSV = EX / "moisture.csv"


def test_predict_percent_for_fraction():
    msg = user_error("moisture", "predict", CSV, "-m", "45")
    assert "not a fraction in [0, 1]" in msg and "percent" in msg


def test_predict_far_outside_range(tmp_path):
    p = tmp_path / "m.csv"   # moisture 0.1-0.3: 0.9 is farther out than the span 0.2
    p.write_text("moisture,aor_deg\n0.1,30\n0.2,31.2\n0.3,32.9\n0.25,32\n")
    msg = user_error("moisture", "predict", p, "-m", "0.9")
    assert "outside the data's range" in msg and "percent" in msg


def test_check_moisture_library():
    assert check_moisture(0.3, (0.1, 0.4)) == 0.3
    assert check_moisture(0.65, (0.1, 0.4)) == 0.65          # within one span: extrapolation
    for bad, text in [(-1, "not a fraction"), (45, "percent"), (0.8, "outside the data's range"),
                      (float("nan"), "finite"), ("x", "a number")]:
        with pytest.raises(InputError, match=text):
            check_moisture(bad, (0.1, 0.4))
    an = fit_moisture([0.1, 0.2, 0.3, 0.4], [30, 31, 33, 34])
    with pytest.raises(InputError, match="percent"):
        check_moisture(45, an)


@pytest.mark.parametrize("rows, text", [
    ("-0.1,30\n0.2,31\n0.3,33\n", "moisture -0.1 is negative"),
    ("10,30\n20,31\n30,33\n", "above 1: moisture is a fraction in [0, 1] (percent? divide by 100)"),
    ("0.1,30\n0.2,133\n0.3,33\n", "angle of repose 133° is outside (0, 90)"),
    ("0.1,0\n0.2,31\n0.3,33\n", "angle of repose 0° is outside (0, 90)"),
])
def test_fit_refuses(tmp_path, rows, text):
    p = tmp_path / "m.csv"
    p.write_text("moisture,aor_deg\n" + rows)
    assert text in user_error("moisture", "fit", p)


def test_fit_refuses_repeated_column(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("moisture,aor_deg,moisture\n0.1,30,0.5\n0.2,31,0.6\n0.3,33,0.7\n")
    assert "column 'moisture' appears more than once" in user_error("moisture", "fit", p)


def test_fit_directory(tmp_path):
    assert "is a directory" in user_error("moisture", "fit", tmp_path)


@pytest.mark.parametrize("value, text", [(45, "percent"), (-1, r"not a fraction in \[0, 1\]")])
def test_campaign_moisture_target(value, text):
    """A campaign's [target.moisture] goes through the same check (predict_aor)."""
    from demcal.calibrate.campaign import measured_target
    from demcal.config.base import validate
    from demcal.config.campaign import CampaignConfig

    cfg = validate(CampaignConfig, {
        "target": {"moisture": {"data": str(CSV), "moisture": value}},
        "factors": [{"name": "f", "key": "particle_particle.static_friction", "low": 0.2,
                     "high": 0.8}]}, "c.toml")
    with pytest.raises(InputError, match=text):
        measured_target(cfg, EX)
