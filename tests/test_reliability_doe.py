"""Issue 13, doe: impossible counts, negative seeds and runaway requests are one-line errors."""

from pathlib import Path

import pytest

from reliability_helpers import invoke, user_error

EX = Path(__file__).resolve().parents[1] / "examples"
FACTORS = EX / "doe/factors.toml"


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    p = tmp_path_factory.mktemp("doe") / "m.json"
    code, out = invoke("doe", "analyze", "rsm", EX / "doe/bbd_results.csv", "--response", "aor_deg",
                       "--save-model", p)
    assert code == 0, out
    return p


@pytest.mark.parametrize("args, text", [
    (["-n", "0"], "number of solutions must be an integer >= 1, got 0"),
    (["--starts", "0"], "number of starts must be an integer >= 1, got 0"),
    (["--seed", "-1"], "seed must be a non-negative integer, got -1"),
    (["--starts", "100000000"], "optimizer starts"),
])
def test_optimize_refuses(model, args, text):
    msg = user_error("doe", "optimize", model, "--target", "35", *args)
    assert text in msg


def test_optimize_starts_names_estimate_and_limit(model):
    msg = user_error("doe", "optimize", model, "--target", "35", "--starts", "100000000")
    assert "more than the limit" in msg and ("would take" in msg or "memory" in msg)
    assert "--force" in msg


def test_optimize_time_limit_names_estimate(model):
    # 2 million starts fit in memory but not in the 10-minute budget
    msg = user_error("doe", "optimize", model, "--target", "35", "--starts", "2000000")
    assert "would take" in msg and "ms each, measured" in msg and "limit 10 min" in msg


@pytest.mark.parametrize("args, text", [
    (["--replicates", "100000000"], "needs about"),
    (["--replicates", "0"], "replicates must be an integer >= 1"),
    (["--seed", "-1"], "seed must be a non-negative integer"),
    (["--center-points", "1000000000"], "needs about"),
])
def test_design_refuses(tmp_path, args, text):
    msg = user_error("doe", "design", "pb", FACTORS, "--out", tmp_path / "d.csv", *args)
    assert text in msg
    assert not (tmp_path / "d.csv").exists()


def test_design_memory_message_names_limit(tmp_path):
    msg = user_error("doe", "design", "bbd", FACTORS, "--out", tmp_path / "d.csv",
                     "--replicates", "100000000")
    assert "of memory, more than the limit" in msg and "available" in msg


def test_steepest_steps(tmp_path, model):
    msg = user_error("doe", "steepest", model, "--out", tmp_path / "p.csv", "--steps", "0")
    assert "steps must be an integer >= 1" in msg
