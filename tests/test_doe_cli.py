"""CLI: `demcal doe design|analyze|optimize` and `demcal moisture fit|predict`.

Success paths run in-process (typer's CliRunner); error paths run `python -m demcal` in a
subprocess to check the one-line `error:` message and exit code 2.
"""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from demcal.cli import app
from demcal.errors import InputError

EX = Path(__file__).resolve().parents[1] / "examples"

runner = CliRunner()
FACTORS = str(EX / "doe/factors.toml")


def ok(*args):
    res = runner.invoke(app, list(args))
    assert res.exit_code == 0, (res.output, res.exception)
    return res.stdout


def user_error(*args):
    """In-process: the verb raises a one-line InputError (main() turns it into exit 2)."""
    res = runner.invoke(app, list(args))
    assert isinstance(res.exception, InputError), (res.output, res.exception)
    msg = str(res.exception)
    assert "\n" not in msg
    return msg


def fails(*args):
    res = subprocess.run([sys.executable, "-m", "demcal", *args], capture_output=True, text=True)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    return lines[0]


def test_design_pb_and_bbd(tmp_path):
    out = tmp_path / "pb.csv"
    d = json.loads(ok("doe", "design", "pb", FACTORS, "--out", str(out), "--json"))
    df = pd.read_csv(out)
    assert d["n_runs"] == 20 == len(df) and len(d["factors"]) == 10 and len(d["dummy_columns"]) == 9
    assert df.seed.is_unique
    out2 = tmp_path / "bbd.csv"
    ok("doe", "design", "bbd", FACTORS, "--out", str(out2), "--center-points", "5", "--randomize")
    df2 = pd.read_csv(out2)
    assert len(df2) == 17 and list(df2.columns[5:]) == ["pp_static_friction", "pp_rolling_friction", "surface_energy"]
    assert "Box-Behnken" in ok("doe", "design", "bbd", FACTORS, "--out", str(out2), "--factors",
                               "poisson,density,surface_energy,pp_restitution")


def test_analyze_screening_and_rsm_json_contract(tmp_path):
    s = json.loads(ok("doe", "analyze", "screening", str(EX / "doe/pb_results.csv"), "--response", "aor_deg",
                      "--json", "--plots", str(tmp_path)))
    assert set(s["significant"]) == {"pp_static_friction", "pp_rolling_friction", "surface_energy"}
    assert set(s["effects"]) == set(s["p_values"]) and len(s["effects"]) == 10
    assert (tmp_path / "pareto.png").stat().st_size > 1000
    assert (tmp_path / "main_effects.png").stat().st_size > 1000
    model = tmp_path / "m.json"
    r = json.loads(ok("doe", "analyze", "rsm", str(EX / "doe/bbd_results.csv"), "--response", "aor_deg",
                      "--save-model", str(model), "--json", "--plots", str(tmp_path)))
    for k in ("coefficients", "r_squared", "adj_r_squared", "pred_r_squared", "lack_of_fit_p", "anova"):
        assert k in r
    assert {"Intercept", "pp_static_friction", "surface_energy^2", "pp_static_friction*surface_energy"} <= set(r["coefficients"])
    assert r["r_squared"] > 0.99 and r["lack_of_fit_p"] is not None
    assert [a["source"] for a in r["anova"]][:2] == ["Model", "Linear"]
    for png in ("contours.png", "surfaces.png", "residuals.png"):
        assert (tmp_path / png).stat().st_size > 1000
    text = ok("doe", "analyze", "rsm", str(EX / "doe/bbd_results.csv"), "--response", "aor_deg", "--reduce")
    assert "Analysis of variance" in text and "Lack-of-Fit" in text

    o = json.loads(ok("doe", "optimize", str(model), "--target", "43.05", "--json", "--solutions", "3"))
    assert 1 <= len(o["solutions"]) <= 3
    for sol in o["solutions"]:
        assert set(sol) >= {"factors", "predicted", "desirability"}
        assert abs(sol["predicted"] - 43.05) < 0.01 and sol["desirability"] > 0.999
    assert o["family"]["points"] and o["warnings"] == []
    text = ok("doe", "optimize", str(model), "--target", "43.05", "--fix", "pp_static_friction=1.0",
              "--fix", "pp_rolling_friction=0.11")
    assert "Solutions" in text


def test_steepest_path_from_a_screening_model(tmp_path):
    model = tmp_path / "s.json"
    ok("doe", "analyze", "screening", str(EX / "doe/pb_results.csv"), "--response", "aor_deg", "--save-model", str(model))
    sig = "pp_static_friction,pp_rolling_friction,surface_energy"
    d = json.loads(ok("doe", "steepest", str(model), "--out", str(tmp_path / "p.csv"), "--toward", "20",
                      "--factors", sig, "--json"))
    assert d["direction"] == "descent"
    path = pd.read_csv(tmp_path / "p.csv")
    assert path.aor_deg_predicted.is_monotonic_decreasing
    assert path.density.nunique() == 1  # not among the moving factors
    # the factor with the largest effect (surface energy) moves one step = 0.25 coded = 0.1875 J/m^2
    assert path.surface_energy.diff().dropna().round(10).unique().tolist() == [-0.1875]


def test_optimize_unreachable_target_warns(tmp_path):
    # 89°: an angle (issue 26 refuses angle targets outside (0°, 90°)) beyond the model's reach
    model = tmp_path / "m.json"
    ok("doe", "analyze", "rsm", str(EX / "doe/bbd_results.csv"), "--response", "aor_deg", "--save-model", str(model))
    res = subprocess.run([sys.executable, "-m", "demcal", "doe", "optimize", str(model), "--target", "89",
                          "--json", "--no-family", "--starts", "8"], capture_output=True, text=True)
    assert res.returncode == 0
    assert res.stderr.startswith("warning: target 89 of aor_deg is outside the reachable range")
    out = json.loads(res.stdout)
    assert out["solutions"][0]["predicted"] == pytest.approx(out["reachable"]["aor_deg"][1], abs=1e-3)


def test_moisture_fit_and_predict_chain(tmp_path):
    f = json.loads(ok("moisture", "fit", str(EX / "moisture.csv"), "--json", "--plot", str(tmp_path / "m.png")))
    assert set(f["fits"]) == {"linear", "exponential"} and f["best"] in f["fits"]
    assert (tmp_path / "m.png").stat().st_size > 1000
    saved = tmp_path / "fit.json"
    ok("moisture", "fit", str(EX / "moisture.csv"), "--save", str(saved))
    model = tmp_path / "rsm.json"
    ok("doe", "analyze", "rsm", str(EX / "doe/bbd_results.csv"), "--response", "aor_deg", "--save-model", str(model))
    p = json.loads(ok("moisture", "predict", str(saved), "--moisture", "0.45", "--rsm", str(model), "--json",
                      "--solutions", "2"))
    assert p["interval"][0] < p["aor_deg"] < p["interval"][1]
    assert p["solutions"] and all(abs(s["predicted"] - p["aor_deg"]) < 0.01 for s in p["solutions"])
    p2 = json.loads(ok("moisture", "predict", str(EX / "moisture.csv"), "--moisture", "0.45", "--json"))
    assert p2["aor_deg"] == pytest.approx(p["aor_deg"], rel=1e-9)


def test_cli_bad_input(tmp_path):
    assert "design type must be pb or bbd" in user_error("doe", "design", "ccd", FACTORS, "--out", str(tmp_path / "x.csv"))
    df = pd.read_csv(str(EX / "doe/bbd_results.csv"))
    p = tmp_path / "r.csv"
    df.drop(columns="surface_energy").to_csv(p, index=False)
    assert "missing factor column(s): surface_energy" in user_error(
        "doe", "analyze", "rsm", str(p), "--response", "aor_deg", "--factors-file", FACTORS,
        "--factors", "pp_static_friction,pp_rolling_friction,surface_energy")
    df.iloc[:7].to_csv(p, index=False)
    assert "fewer than the 10 terms" in fails("doe", "analyze", "rsm", str(p), "--response", "aor_deg")
    d2 = df.copy()
    d2["surface_energy"] = 0.5
    d2.to_csv(p, index=False)
    assert "constant" in user_error("doe", "analyze", "rsm", str(p), "--response", "aor_deg",
                               "--factors", "pp_static_friction,pp_rolling_friction,surface_energy")
    d3 = df.astype({"aor_deg": object})
    d3.loc[4, "aor_deg"] = "n/a?"
    d3.to_csv(p, index=False)
    assert "non-numeric cell" in user_error("doe", "analyze", "rsm", str(p), "--response", "aor_deg")
    assert "no such file" in user_error("doe", "optimize", str(tmp_path / "none.json"), "--target", "40")
    m = tmp_path / "few.csv"
    m.write_text("moisture,aor_deg\n0.1,30\n0.2,31\n")
    assert "at least 3 points" in fails("moisture", "fit", str(m))
    assert "not a number" in user_error("moisture", "predict", str(EX / "moisture.csv"), "--moisture", "wet")
