"""The multi-fidelity strategy end to end on a known pair of functions (issue 22): a command
scene whose cheap level is a biased copy of its top level, two targets in one campaign."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from calibrate_helpers import cli_env, known_true

# the top level is the closed-loop tests' known surface; the cheap one is biased and tilted
# (0.8 f + 5 + 2c − 1.5a², the pair of docs/fidelity.md); noise sd 0.5° at both levels
SCRIPT = r'''
import json, random, sys
params, out = sys.argv[1], sys.argv[2]
spec = json.load(open(params))
p, seed = spec["parameters"], int(spec["seed"])
a, b, c = (2 * float(p.get(k, 0.5)) - 1 for k in ("x1", "x2", "x3"))
top = 40 + 6 * a + 4 * b + 3 * c + 1.5 * a * b - 2 * a * a - b * b
y = top if int(p.get("fidelity", 1)) == 1 else 0.8 * top + 5 + 2 * c - 1.5 * a * a
y += random.Random(seed).gauss(0.0, 0.5)
json.dump({"responses": {"angle_deg": y}, "wall_time_s": 100.0 if int(p.get("fidelity", 1)) == 1 else 1.0},
          open(out + "/result.json", "w"))
'''

TARGETS = (42.0, 37.0)
TOL = 1.0


def write_campaign(folder: Path, seed: int) -> Path:
    script = folder / "pair.py"
    script.write_text(SCRIPT)
    fac = "".join(f'\n[[factors]]\nname = "{n}"\nkey = "{n}"\nlow = 0.0\nhigh = 1.0\n'
                  for n in ("x1", "x2", "x3"))
    targets = "".join(f'\n[[targets]]\nname = "t{i}"\nangle_deg = {t}\ntolerance_deg = {TOL}\n'
                      for i, t in enumerate(TARGETS))
    text = f'''name = "pair"
scene = "command"
strategy = "multifidelity"
workers = 2

[command]
argv = ["{{python}}", "{script}", "{{params}}", "{{out}}"]
parameters = ["x1", "x2", "x3"]
responses = ["angle_deg"]
timeout_s = 20.0

[verification]
replicates = 3

[multifidelity]
seed = {seed}
cheap_initial = 12
max_cheap_runs = 30
max_top_runs_per_target = 6

[[multifidelity.levels]]
name = "cheap"
set = ["fidelity=0"]
cost = 1.0

[[multifidelity.levels]]
name = "top"
set = ["fidelity=1"]
cost = 100.0
{targets}{fac}'''
    p = folder / "pair.toml"
    p.write_text(text)
    return p


def _calibrate(path: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "demcal", "calibrate", str(path), "--out", str(out)],
                          capture_output=True, text=True, env=cli_env(), timeout=600)


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    out = []
    for seed in (1,):   # one seed here (~2 min); the surrogate's 5-seed comparison: test_multifidelity.py
        d = tmp_path_factory.mktemp(f"mf{seed}")
        p = write_campaign(d, seed)
        r = _calibrate(p, d / "out")
        out.append((r, d / "out", p))
    return out


def test_both_targets_verified_within_the_top_level_budget(campaigns):
    for r, out, _ in campaigns:
        assert r.returncode == 0, r.stderr[-2000:]
        cal = json.loads((out / "calibration.json").read_text())
        assert cal["verdict"] == "verified", cal["verdict_reason"]
        for sol, t in zip(cal["solutions"], TARGETS):
            assert sol["verified"]
            assert sol["top_runs"] <= 6
            assert sol["verification"]["n"] == 3
            f = sol["factors"]
            # the noise-free top level at the answer: within the tolerance plus the 95 % half
            # width of a 3-run mean at sd 0.5° (the verification can be lucky by that much)
            assert abs(known_true(f["x1"], f["x2"], f["x3"]) - t) <= TOL + 1.25
        mf = cal["multifidelity"]
        assert mf["runs_per_level"]["top"] <= 12
        assert mf["rho"] and all(0.05 <= r["rho"] <= 5 for r in mf["rho"])
        # the cheap level is a smooth quadratic plus 0.5° of noise: its GP predicts each run
        # from the others well, and to about the noise
        fit = mf["cheap_fit"]
        assert fit["runs"] == mf["runs_per_level"]["cheap"] and fit["loo_q2"] > 0.8
        assert 0.2 < fit["loo_rmse_deg"] < 2.0
        html = (out / "report.html").read_text()
        assert html.count("Multi-fidelity design") == 1 and "Q² = " in html
        assert "verdict: verified" in r.stdout


def test_each_target_gets_its_intervals_and_identifiability(campaigns):
    """One angle cannot pin three factors: each target's answer has 2 unresolved directions,
    and its posterior draws lie on the top level's level set of that target (issue 21 item 5
    for the multi-fidelity strategy)."""
    import numpy as np

    r, out, _ = campaigns[0]
    cal = json.loads((out / "calibration.json").read_text())
    ide, iv = cal["identifiability"], cal["intervals"]
    assert set(ide["by_target"]) == set(iv["by_target"]) == {"t0", "t1"}
    html = (out / "report.html").read_text()
    for name, t, sol in zip(("t0", "t1"), TARGETS, cal["solutions"]):
        rec = ide["by_target"][name]
        assert rec["n_unresolved"] == 2, rec["singular_values"]
        assert rec["singular_values"][0] > 1.0
        ints = iv["by_target"][name]
        assert ints["samples"] > 1000 and 0.1 < ints["acceptance"] < 0.7
        for f in ("x1", "x2", "x3"):
            assert ints["factors"][f]["best"] == pytest.approx(sol["factors"][f])
        # the draws hit the target on the noise-free top level: within the tolerance plus
        # the surrogate's few-run uncertainty, for most of them
        X = np.loadtxt(out / f"interval_samples_{name}.csv", delimiter=",", skiprows=1)
        miss = np.abs(np.array([known_true(*x) for x in X]) - t)
        assert np.median(miss) < 1.5, np.median(miss)
        assert (out / f"intervals_{name}.png").is_file()
        assert f"Credible intervals (90 %): {name}" in html
    assert "unresolved direction(s) of 3" in r.stdout


def test_resume_reuses_every_run(campaigns, tmp_path):
    r, out, p = campaigns[0]
    again = _calibrate(p, out)
    assert again.returncode == 0, again.stderr[-2000:]
    cal = json.loads((out / "calibration.json").read_text())
    assert cal["bookkeeping"]["ran"] == 0
    assert cal["bookkeeping"]["reused"] == len(cal["multifidelity"]["runs"])


def test_levels_are_required_and_two(tmp_path):
    p = write_campaign(tmp_path, 1)
    text = p.read_text()
    head = text[:text.index("[[multifidelity.levels]]")]
    p.write_text(head + "".join(f'\n[[targets]]\nangle_deg = {t}\n' for t in TARGETS[:1])
                 + '\n[[factors]]\nname = "x1"\nkey = "x1"\nlow = 0.0\nhigh = 1.0\n')
    r = _calibrate(p, tmp_path / "out")
    assert r.returncode == 2
    assert "needs [[multifidelity.levels]]" in r.stderr
    assert "Traceback" not in r.stderr
