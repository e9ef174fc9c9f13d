"""`demcal repose` end to end on a tiny, short run (exit 0, JSON, files)."""

import json
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_repose_cli_json(tmp_path):
    out = tmp_path / "run"
    res = subprocess.run(
        [sys.executable, "-m", "demcal", "repose", str(EXAMPLES / "repose_quick.toml"), "--out", str(out),
         "--set", "particles.count=60", "--set", "run.t_end=0.03", "--set", "run.output_every=0.01", "--json"],
        capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    printed = json.loads(res.stdout)
    rec = json.loads((out / "result.json").read_text())
    assert printed["n_particles"] == rec["n_particles"] == 60
    assert rec["stopped_because"] == "t_end"  # 30 ms: still pouring
    assert abs(rec["simulated_time_s"] - 0.03) < 1e-4
    assert rec["config"]["particles"]["count"] == 60
    assert (out / "heap_side.png").is_file() and (out / "trajectory.npz").is_file()
    assert (out / "vtk").is_dir()
