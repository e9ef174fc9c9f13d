"""Issue 13, output paths: an --out that is a file, or under a file, is a one-line error."""

from pathlib import Path

import pytest

from reliability_helpers import user_error

EX = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture
def a_file(tmp_path):
    p = tmp_path / "plain.txt"
    p.write_text("x")
    return p


def _verbs(out, tmp_path):
    return {
        "simulate": ["simulate", EX / "scenes/bounce.toml", "--out", out],
        "repose": ["repose", EX / "repose_quick.toml", "--out", out],
        "calibrate": ["calibrate", EX / "campaign_demo.toml", "--out", out],
    }


@pytest.mark.parametrize("verb", ["simulate", "repose", "calibrate"])
def test_out_dir_is_a_file(a_file, tmp_path, verb):
    msg = user_error(*_verbs(a_file, tmp_path)[verb])
    assert "is an existing file, not a folder" in msg


@pytest.mark.parametrize("verb", ["simulate", "repose", "calibrate"])
def test_out_dir_parent_is_a_file(a_file, tmp_path, verb):
    msg = user_error(*_verbs(a_file / "sub", tmp_path)[verb])
    assert f"{a_file} is a file, not a folder" in msg


def test_doe_and_moisture_out_files(a_file, tmp_path):
    factors = EX / "doe/factors.toml"
    assert "is a folder" in user_error("doe", "design", "pb", factors, "--out", tmp_path)
    assert "is a file, not a folder" in user_error("doe", "design", "pb", factors, "--out", a_file / "d.csv")
    assert "is an existing file, not a folder" in user_error(
        "doe", "analyze", "rsm", EX / "doe/bbd_results.csv", "-r", "aor_deg", "--plots", a_file)
    assert "--save-model" in user_error(
        "doe", "analyze", "rsm", EX / "doe/bbd_results.csv", "-r", "aor_deg", "--save-model", tmp_path)
    assert "--save" in user_error("moisture", "fit", EX / "moisture.csv", "--save", a_file / "f.json")
    assert "--plot" in user_error("moisture", "fit", EX / "moisture.csv", "--plot", tmp_path)
