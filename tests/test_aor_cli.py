"""`demcal aor image` and `demcal demo`: results per the JSON contract, and every bad input
ends with one line on stderr and exit code 2."""

import json
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from demcal.aor.synthetic import Scene, gaussian_angle_deg, gaussian_profile, render_photo, save_photo

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cli_helpers import run  # noqa: E402  (tests/cli_helpers.py)

S = 0.3


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    d = tmp_path_factory.mktemp("photos")
    paths = []
    for i, (h, w, tilt) in enumerate([(45.0, 70.0, 1.0), (44.0, 72.0, -2.0), (46.0, 69.0, 3.0)]):
        p = d / f"rep{i + 1}.jpg"
        save_photo(p, render_photo(gaussian_profile(h, w),
                                   Scene(width_px=640, height_px=400, mm_per_px=S, tilt_deg=tilt,
                                         seed=20 + i, extra={"heap_height_mm": h})))
        paths.append((p, gaussian_angle_deg(h, w)))
    return paths


def test_json_contract_and_replicate_statistics(photos, capsys, monkeypatch):
    code, out, err = run(["aor", "image", *[p for p, _ in photos], "--base-diameter-mm", "150",
                          "--json"], capsys, monkeypatch)
    assert code == 0, err
    res = json.loads(out)
    assert set(res) >= {"photos", "mean_deg", "sd_deg"}
    for rec, (p, expected) in zip(res["photos"], photos):
        assert set(rec) >= {"path", "angle_deg", "left_deg", "right_deg", "r_squared", "method",
                            "tilt_deg", "mm_per_px"}
        assert rec["method"] == "gaussian" and rec["path"] == str(p)
        assert abs(rec["angle_deg"] - expected) < 0.5
        assert rec["mm_per_px"] == pytest.approx(S, rel=0.005)
    angles = [r["angle_deg"] for r in res["photos"]]
    assert res["mean_deg"] == pytest.approx(np.mean(angles))
    assert res["sd_deg"] == pytest.approx(np.std(angles, ddof=1))


def test_table_and_plot(photos, tmp_path, capsys, monkeypatch):
    png = tmp_path / "fit.png"
    code, out, err = run(["aor", "image", photos[0][0], "--mm-per-px", S, "--per-flank",
                          "--plot", png], capsys, monkeypatch)
    assert code == 0, err
    assert "rep1.jpg" in out and "left" in out
    img = iio.imread(png)
    assert img.shape[0] > 300 and img[..., :3].std() > 10


def test_single_photo_has_no_sd(photos, capsys, monkeypatch):
    code, out, _ = run(["aor", "image", photos[1][0], "--mm-per-px", S, "--json"], capsys, monkeypatch)
    res = json.loads(out)
    assert code == 0 and res["sd_deg"] is None
    assert res["mean_deg"] == pytest.approx(res["photos"][0]["angle_deg"])


def _img(tmp_path, name, arr):
    p = tmp_path / name
    iio.imwrite(p, arr)
    return p


def bad_inputs(tmp_path, good):
    rng = np.random.default_rng(1)
    txt = tmp_path / "text.jpg"
    txt.write_text("not an image")
    tiny = np.full((60, 100), 255, np.uint8)          # a heap 11 px wide: too few points to fit
    for i in range(6):
        tiny[40 - i, 45 + i:56 - i] = 0
    box = np.full((300, 400), 240, np.uint8)          # a dark box: a flat "profile"
    box[100:200, 100:300] = 20
    return {
        "missing file": (["aor", "image", tmp_path / "nope.jpg", "--mm-per-px", "0.3"], "no such file"),
        "directory": (["aor", "image", tmp_path, "--mm-per-px", "0.3"], "directory"),
        "not an image": (["aor", "image", txt, "--mm-per-px", "0.3"], "not an image"),
        "blank": (["aor", "image", _img(tmp_path, "blank.png", np.full((200, 300), 250, np.uint8)),
                   "--mm-per-px", "0.3"], "no heap found"),
        "all black": (["aor", "image", _img(tmp_path, "black.png", np.zeros((200, 300, 3), np.uint8)),
                       "--mm-per-px", "0.3"], "no heap found"),
        "noise only": (["aor", "image", _img(tmp_path, "noise.png",
                                             rng.integers(0, 256, (300, 400), dtype=np.uint8)),
                        "--mm-per-px", "0.3"], "no heap found"),
        "both scales": (["aor", "image", good, "--mm-per-px", "0.3", "--base-diameter-mm", "150"],
                        "not both"),
        "no scale": (["aor", "image", good], "give a scale"),
        "negative scale": (["aor", "image", good, "--mm-per-px", "-1"], "positive"),
        "too short": (["aor", "image", _img(tmp_path, "tiny.png", tiny), "--mm-per-px", "0.3"],
                      "too short"),
        "flat": (["aor", "image", _img(tmp_path, "box.png", box), "--mm-per-px", "0.3"], "flat"),
        "plot dir": (["aor", "image", good, "--mm-per-px", "0.3", "--plot", tmp_path / "no/x.png"],
                     "no such directory"),
        "bad heap tone": (["aor", "image", good, "--mm-per-px", "0.3", "--heap", "grey"], "heap"),
    }


@pytest.mark.parametrize("case", ["missing file", "directory", "not an image", "blank", "all black",
                                  "noise only", "both scales", "no scale", "negative scale",
                                  "too short", "flat", "plot dir", "bad heap tone"])
def test_bad_input_one_line_exit_2(case, photos, tmp_path, capsys, monkeypatch):
    args, match = bad_inputs(tmp_path, photos[0][0])[case]
    code, out, err = run(args, capsys, monkeypatch)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert match in lines[0]
    assert "Traceback" not in err


def test_real_process_bad_input_and_help(tmp_path):
    res = subprocess.run([sys.executable, "-m", "demcal", "aor", "image", str(tmp_path / "x.png"),
                          "--mm-per-px", "1"], capture_output=True, text=True)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [f"error: {tmp_path / 'x.png'}: no such file"]
    res = subprocess.run([sys.executable, "-m", "demcal", "aor", "image", "--help"],
                         capture_output=True, text=True)
    assert res.returncode == 0 and "--base-diameter-mm" in res.stdout


def test_demo_from_another_directory(tmp_path):
    res = subprocess.run([sys.executable, "-m", "demcal", "demo", "--json"], capture_output=True,
                         text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert len(out["photos"]) == 6
    for r in out["photos"]:
        assert abs(r["measured_deg"] - r["known_deg"]) < 0.5
        assert abs(r["left_deg"] - r["known_left_deg"]) < 0.5
        assert abs(r["right_deg"] - r["known_right_deg"]) < 0.5
    assert out["replicates"]["n"] == 3


def test_profile_verb_on_a_known_gaussian(tmp_path, capsys, monkeypatch):
    x = np.linspace(-60, 60, 200)
    H, w = 40.0, 60.0
    csv = tmp_path / "p.csv"
    np.savetxt(csv, np.c_[x, H * np.exp(-2 * x**2 / w**2)], delimiter=",", header="x_mm,y_mm",
               comments="")
    code, out, err = run(["aor", "profile", csv, "--json"], capsys, monkeypatch)
    assert code == 0, err
    assert abs(json.loads(out)["angle_deg"] - gaussian_angle_deg(H, w)) < 0.1


def test_particles_verb_matches_library(tmp_path, capsys, monkeypatch):
    from demcal.aor import gaussian_aor, heap_profile
    from demcal.aor.synthetic import sphere_heap

    c, r = sphere_heap(gaussian_profile(30.0, 50.0), 1.5e-3, 100.0, strays=4)
    npz = tmp_path / "trajectory.npz"
    np.savez(npz, t=np.array([0.0, 1.0]), x=np.stack([np.full_like(c, np.nan), c]), radius=r)
    code, out, err = run(["aor", "particles", npz, "--json", "--azimuths", "0,90"], capsys,
                         monkeypatch)
    assert code == 0, err
    res = json.loads(out)
    assert res["angle_deg"] == pytest.approx(
        gaussian_aor(heap_profile(c, r, azimuths_deg=(0, 90))).angle_deg)
    assert res["n_heap"] == c.shape[0] - 4 and res["n_particles"] == c.shape[0]
    code, _, err = run(["aor", "particles", npz, "--frame", "0"], capsys, monkeypatch)
    assert code == 2 and "NaN" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("content, match", [
    ("x,y\n1,2\nfoo,bar\n", "not a number"),
    ("x,y\n", "no data"),
    ("1\n2\n3\n", "two columns"),
    ("0,0\n1,1\n2,0\n", "too short"),
])
def test_profile_verb_bad_tables(tmp_path, capsys, monkeypatch, content, match):
    csv = tmp_path / "bad.csv"
    csv.write_text(content)
    code, _, err = run(["aor", "profile", csv], capsys, monkeypatch)
    assert code == 2 and match in err and len(err.strip().splitlines()) == 1


def test_particles_verb_bad_files(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "x.npz"
    bad.write_text("no")
    code, _, err = run(["aor", "particles", bad], capsys, monkeypatch)
    assert code == 2 and "not a NumPy" in err
    np.savez(tmp_path / "y.npz", q=np.zeros(3))
    code, _, err = run(["aor", "particles", tmp_path / "y.npz"], capsys, monkeypatch)
    assert code == 2 and "radius" in err
