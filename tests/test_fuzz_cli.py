"""Fuzz (issue 13): the CLI on random TOML values, CSV cells and image bytes.

The outcome of every example is exit 0, or exit 2 with one ``error:`` line (click's usage
errors are exit 2 with their usage block) — never a traceback, never a hang. In-process
(typer's CliRunner); the DEM run behind a valid ``simulate``/``repose`` config is replaced
by a stub, so only the checking is fuzzed. Fixed seed, no example database.
"""

import io
import shutil
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from reliability_helpers import (BAD_VALUES, FUZZ, exit_ok_or_2, leaf_paths, mutate, to_toml,
                                 toml_value)

EX = Path(__file__).resolve().parents[1] / "examples"
SCENE = tomllib.loads((EX / "scenes/bounce.toml").read_text())
FACTORS = tomllib.loads((EX / "doe/factors.toml").read_text())
ACTIONS = st.sampled_from(["set", "set", "delete", "extra"])
TMP = Path(tempfile.mkdtemp(prefix="demcal-fuzz-"))
CELLS = st.one_of(st.sampled_from(["", "nan", "inf", "-inf", "1e400", "-1", "0", "abc", '"',
                                   ",", "1,2", "true", "45", "133"]),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr),
                  st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=6))


class _Stop(Exception):
    """Raised by the stubbed DEM run: the config passed every check."""


def _stub(*args, **kwargs):
    raise _Stop


def _run_checked(*args):
    """Like exit_ok_or_2, with the stub's _Stop counted as exit 0."""
    try:
        return exit_ok_or_2(*args)
    except _Stop:
        return 0, ""


@pytest.fixture(scope="module")
def no_dem():
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("demcal.config.scene.build_simulation", _stub)
        mp.setattr("demcal.scenes.repose.run_repose", _stub)
        yield


@FUZZ
@given(path=st.sampled_from(leaf_paths(SCENE)), value=BAD_VALUES, action=ACTIONS)
def test_simulate_scene_values(no_dem, path, value, action):
    p = TMP / "scene.toml"
    p.write_text(to_toml(mutate(SCENE, path, value, action)), encoding="utf-8")
    _run_checked("simulate", p, "--out", TMP / "sim")


@FUZZ
@given(key=st.sampled_from(["material.density", "material.poisson", "particles.count",
                            "particles.radius_mean", "particles.feed_rate", "run.t_end",
                            "run.output_every", "run.dt_rayleigh_fraction", "funnel.height",
                            "funnel.stl", "disc.diameter", "measurement.azimuths_deg",
                            "particle_particle.surface_energy", "preset", "nokey", "a.b.c"]),
       value=BAD_VALUES.filter(lambda v: not isinstance(v, dict)))
def test_repose_set_values(no_dem, key, value):
    _run_checked("repose", EX / "repose_quick.toml", "--out", TMP / "rep",
                 "--set", f"{key}={toml_value(value)}")


@FUZZ
@given(path=st.sampled_from(leaf_paths(FACTORS)), value=BAD_VALUES, action=ACTIONS,
       kind=st.sampled_from(["pb", "bbd"]))
def test_doe_design_factor_values(path, value, action, kind):
    p = TMP / "factors.toml"
    p.write_text(to_toml(mutate(FACTORS, path, value, action)), encoding="utf-8")
    _run_checked("doe", "design", kind, p, "--out", TMP / "design.csv")


def _csv_with(path: Path, cells: list[tuple[int, int, str]]) -> Path:
    lines = path.read_text().splitlines()
    rows = [ln.split(",") for ln in lines if ln and not ln.startswith("#")]
    for r, c, v in cells:
        r %= len(rows)
        rows[r][c % len(rows[r])] = v
    out = TMP / path.name
    out.write_text("\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")
    return out


CELL_EDITS = st.lists(st.tuples(st.integers(0, 40), st.integers(0, 30), CELLS), min_size=1,
                      max_size=3)


@FUZZ
@given(edits=CELL_EDITS)
def test_moisture_fit_cells(edits):
    _run_checked("moisture", "fit", _csv_with(EX / "moisture.csv", edits))


@FUZZ
@given(edits=CELL_EDITS, kind=st.sampled_from(["screening", "rsm"]))
def test_doe_analyze_cells(edits, kind):
    src = EX / ("doe/pb_results.csv" if kind == "screening" else "doe/bbd_results.csv")
    _run_checked("doe", "analyze", kind, _csv_with(src, edits), "--response", "aor_deg")


def _png(arr: np.ndarray) -> bytes:
    import imageio.v3 as iio

    buf = io.BytesIO()
    iio.imwrite(buf, arr, extension=".png")
    return buf.getvalue()


IMAGES = st.one_of(
    st.binary(max_size=2000),
    st.binary(max_size=500).map(lambda b: b"\x89PNG\r\n\x1a\n" + b),
    st.binary(max_size=500).map(lambda b: b"\xff\xd8\xff\xe0" + b),
    st.tuples(st.integers(1, 40), st.integers(1, 40), st.integers(0, 2**32 - 1)).map(
        lambda t: _png(np.random.default_rng(t[2]).integers(0, 256, (t[0], t[1]), dtype=np.uint8))),
    st.tuples(st.integers(1, 40), st.integers(1, 40), st.integers(0, 255)).map(
        lambda t: _png(np.full((t[0], t[1]), t[2], dtype=np.uint8))),
)


@FUZZ
@given(data=IMAGES, suffix=st.sampled_from([".png", ".jpg", ".tif"]))
def test_aor_image_bytes(data, suffix):
    p = TMP / f"photo{suffix}"
    p.write_bytes(data)
    _run_checked("aor", "image", p, "--mm-per-px", "0.1")


def teardown_module():
    shutil.rmtree(TMP, ignore_errors=True)
