"""Issue 21, items 3-5 on a known 3-factor black box with 3 responses (the command scene):
several targets, the composite desirability, the identifiability report and the intervals."""

import json
import time

import numpy as np
import pytest

from calibrate_helpers import (MULTI_TRUTH, write_multi_campaign)
from demcal.calibrate.campaign import run_campaign

ALL = ("angle_deg", "bulk_density_kg_m3", "drain_time_s")
STUDY = """
stages = ["response_surface", "verification"]
[response_surface]
factors = ["x1", "x2", "x3"]
center_points = 3
[verification]
solutions = 1
replicates = 3
refinements = 1
"""


def _study(tmp_path, responses, name):
    camp = write_multi_campaign(tmp_path, responses, extra=STUDY, name=f"{name}.toml")
    t0 = time.perf_counter()
    res = run_campaign(camp, tmp_path / name, progress=False)
    return res, json.loads((tmp_path / name / "calibration.json").read_text()), time.perf_counter() - t0


def _within(factors, frac=0.05):
    return all(abs(factors[n] - v) <= frac * 1.0 for n, v in zip(("x1", "x2", "x3"), MULTI_TRUTH))


def test_study_three_targets_find_the_unique_solution_and_pin_every_direction(tmp_path):
    res, cal, wall = _study(tmp_path, ALL, "all3")
    assert cal["verdict"] == "verified", cal["verdict_reason"]
    best = cal["best"]["factors"]
    assert _within(best), best
    # one surface per target and the composite desirability
    assert set(cal["response_surfaces"]) == {"angle", "bulk", "drain"}
    assert "Derringer" in cal["desirability"]["method"]
    assert set(cal["best"]["verifications"]) == {"angle", "bulk", "drain"}
    ide = cal["identifiability"]
    assert ide["n_unresolved"] == 0 and min(ide["singular_values"]) > 1.0
    assert ide["responses"] == ["angle", "bulk", "drain"]
    # each target's own noise, in its own unit (never pooled across units)
    nb = cal["noise_by_target"]
    assert 0.03 < nb["angle"]["sd"] < 0.3 and 0.6 < nb["bulk"]["sd"] < 6.0
    iv = cal["intervals"]
    assert iv["level"] == 0.9 and iv["samples"] > 1000
    for n, v in zip(("x1", "x2", "x3"), MULTI_TRUTH):
        f = iv["factors"][n]
        assert f["low"] <= v <= f["high"], (n, f)
        assert f["high"] - f["low"] < 0.1            # pinned: well under a tenth of the range
    # jointly too: 90 % of the draws in a few of the 10³ cells (a cube of 0.1 would be 1-8)
    assert iv["joint"]["box_volume_fraction"] <= 0.01 and iv["joint"]["generalized_sd"] < 0.05
    for png in ("identifiability.png", "intervals.png"):
        assert (tmp_path / "all3" / png).is_file()
    html = (tmp_path / "all3" / "report.html").read_text()
    assert "Identifiability" in html and "Credible intervals" in html
    print(f"study, 3 targets: {cal['runs_used']} runs, {wall:.1f} s")


def test_study_the_angle_alone_leaves_two_directions_and_names_them(tmp_path):
    _, cal, wall = _study(tmp_path, ("angle_deg",), "angle")
    ide = cal["identifiability"]
    assert ide["n_unresolved"] == 2
    words = [u["words"] for u in ide["unresolved"]]
    assert all(" up" in w or " down" in w for w in words)
    # both unresolved directions are orthogonal to the angle's scaled slope at the best point
    S = np.array(ide["sensitivity"])[0]
    for u in ide["unresolved"]:
        v = np.array([u["direction"][n] for n in ("x1", "x2", "x3")])
        assert abs(v @ S) / np.linalg.norm(S) < 1e-6
    # and the intervals are wide along them: wider than with all three targets
    assert max(f["high"] - f["low"] for f in cal["intervals"]["factors"].values()) > 0.3
    # a sheet across the box (two free directions): many cells, not a few
    assert cal["intervals"]["joint"]["box_volume_fraction"] > 0.05
    print("joint, angle alone:", cal["intervals"]["joint"])
    print(f"study, angle alone: {wall:.1f} s, {words}")


def test_study_two_responses_leave_one_direction(tmp_path):
    _, cal, wall = _study(tmp_path, ("angle_deg", "bulk_density_kg_m3"), "two")
    ide = cal["identifiability"]
    assert ide["n_unresolved"] == 1
    S = np.array(ide["sensitivity"])
    v = np.array([ide["unresolved"][0]["direction"][n] for n in ("x1", "x2", "x3")])
    null = np.cross(S[0], S[1])
    assert abs(abs(v @ null) / np.linalg.norm(null) - 1.0) < 1e-6
    print(f"study, two responses: {wall:.1f} s, {ide['unresolved'][0]['words']}")


def test_bayes_three_targets_find_the_unique_solution(tmp_path):
    camp = write_multi_campaign(tmp_path, ALL, strategy="bayes",
                                extra="[bayes]\nbudget = 45\ninitial = 8\nseed = 1\n[verification]\nreplicates = 3\n")
    t0 = time.perf_counter()
    res = run_campaign(camp, tmp_path / "b", progress=False)
    wall = time.perf_counter() - t0
    cal = json.loads((tmp_path / "b" / "calibration.json").read_text())
    assert cal["verdict"] == "verified", cal["verdict_reason"]
    assert _within(cal["best"]["factors"]), cal["best"]["factors"]
    ide = cal["identifiability"]
    assert ide["n_unresolved"] == 0 and ide["surrogate"] == "Gaussian process"
    iv = cal["intervals"]
    for n, v in zip(("x1", "x2", "x3"), MULTI_TRUTH):
        assert iv["factors"][n]["low"] <= v <= iv["factors"][n]["high"], (n, iv["factors"][n])
    assert (tmp_path / "b" / "intervals.png").is_file()
    print(f"bayes, 3 targets: {cal['runs_used']} runs, {wall:.1f} s")


def test_cli_summary_names_the_unresolved_direction_and_the_intervals(tmp_path):
    import subprocess

    from calibrate_helpers import PYTHON, cli_env

    camp = write_multi_campaign(tmp_path, ("angle_deg", "bulk_density_kg_m3"),
                                extra=STUDY.replace("refinements = 1", "refinements = 0"))
    r = subprocess.run([PYTHON, "-m", "demcal", "calibrate", str(camp), "--out", str(tmp_path / "o")],
                       env=cli_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    out = " ".join(r.stdout.split())      # rich may wrap long lines
    assert "bulk: target 1545 kg/m³" in out
    assert "identifiability: 1 unresolved direction(s) of 3" in out
    assert "x3 up with x1 down" in out
    assert "90 % credible intervals: x1 " in out
    assert r.stdout.strip().splitlines()[-1].startswith("verdict: verified")


def test_bayes_the_angle_alone_leaves_two_directions(tmp_path):
    camp = write_multi_campaign(tmp_path, ("angle_deg",), strategy="bayes",
                                extra="[bayes]\nbudget = 20\ninitial = 6\nseed = 2\n[verification]\nreplicates = 3\n")
    run_campaign(camp, tmp_path / "b1", progress=False)
    cal = json.loads((tmp_path / "b1" / "calibration.json").read_text())
    ide = cal["identifiability"]
    assert ide["n_unresolved"] == 2 and len(ide["unresolved"]) == 2
    assert all(" with " in u["words"] or "alone" in u["words"] for u in ide["unresolved"])
    # the GP's posterior of the factors spreads along the unresolved plane
    assert max(f["high"] - f["low"] for f in cal["intervals"]["factors"].values()) > 0.3
    # a sheet across the box (two free directions): many cells, not a few
    assert cal["intervals"]["joint"]["box_volume_fraction"] > 0.05
    print("joint, angle alone:", cal["intervals"]["joint"])
