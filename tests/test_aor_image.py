"""Photos → profile (demcal.aor.image) on synthetic photos whose answer is known."""

import json
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from approx_json import assert_json_close, perturbed

from demcal.aor import gaussian_aor
from demcal.aor.examples import EXAMPLES
from demcal.aor.image import photo_profile
from demcal.aor.synthetic import (Scene, gaussian_angle_deg, gaussian_profile, known_answer,
                                  render_photo, rounded_cone_profile, save_photo,
                                  split_gaussian_profile)
from demcal.errors import InputError

EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "examples" / "photos"
S = 0.3          # mm per px of the small test photos (150 mm disc ≈ 500 px)


def small_scene(**kw):
    kw.setdefault("extra", {"heap_height_mm": 45.0})
    return Scene(width_px=640, height_px=400, mm_per_px=S, **kw)


@pytest.mark.parametrize("tilt", [-5.0, -2.0, 0.0, 3.0, 5.0])
def test_gaussian_photo_with_tilt(tmp_path, tilt):
    fn = gaussian_profile(45.0, 70.0)
    path = tmp_path / "heap.jpg"
    save_photo(path, render_photo(fn, small_scene(tilt_deg=tilt, seed=int(tilt * 10) + 50)))
    pp = photo_profile(path, base_diameter_mm=150.0)
    assert pp.tilt_deg == pytest.approx(tilt, abs=0.1)
    assert pp.mm_per_px == pytest.approx(S, rel=0.005)
    expected = gaussian_angle_deg(45.0, 70.0)
    single = gaussian_aor(pp.profile)
    flanks = gaussian_aor(pp.profile, per_flank=True)
    assert abs(single.angle_deg - expected) < 0.5
    assert abs(flanks.left_deg - expected) < 0.5 and abs(flanks.right_deg - expected) < 0.5


def test_tilt_not_corrected_is_wrong(tmp_path):
    # the correction matters: left uncorrected, a 5° tilt biases each flank by about 5°
    fn = gaussian_profile(45.0, 70.0)
    path = tmp_path / "heap.png"
    save_photo(path, render_photo(fn, small_scene(tilt_deg=5.0, seed=1)))
    raw = gaussian_aor(photo_profile(path, base_diameter_mm=150.0, correct_tilt=False).profile,
                       per_flank=True)
    assert raw.left_deg - raw.right_deg > 6.0


def test_lopsided_photo_both_flanks(tmp_path):
    fn = split_gaussian_profile(44.0, 58.0, 80.0, xc_mm=-6.0)
    path = tmp_path / "lop.jpg"
    save_photo(path, render_photo(fn, small_scene(tilt_deg=-3.0, seed=2)))
    truth = known_answer(fn, 150.0, S)["per_flank"]
    fit = gaussian_aor(photo_profile(path, base_diameter_mm=150.0).profile, per_flank=True)
    assert abs(fit.left_deg - truth["left_deg"]) < 0.5
    assert abs(fit.right_deg - truth["right_deg"]) < 0.5
    assert truth["left_deg"] - truth["right_deg"] > 8     # the flanks really differ


def test_light_heap_on_dark_background(tmp_path):
    fn = rounded_cone_profile(50.0, 36.0, 15.0)
    path = tmp_path / "light.jpg"
    save_photo(path, render_photo(fn, small_scene(tilt_deg=2.0, seed=3, light_heap=True)))
    pp = photo_profile(path, base_diameter_mm=150.0)
    assert not pp.heap_is_dark
    truth = known_answer(fn, 150.0, S)["gaussian"]["angle_deg"]
    assert abs(gaussian_aor(pp.profile).angle_deg - truth) < 0.5
    forced = photo_profile(path, base_diameter_mm=150.0, heap="light")
    np.testing.assert_allclose(forced.profile.y_mm, pp.profile.y_mm)


def test_scale_options_agree_and_height_is_right(tmp_path):
    fn = gaussian_profile(45.0, 70.0)
    path = tmp_path / "heap.png"
    save_photo(path, render_photo(fn, small_scene(seed=4)))
    a = photo_profile(path, base_diameter_mm=150.0)
    b = photo_profile(path, mm_per_px=S)
    assert a.mm_per_px == pytest.approx(S, rel=0.005)
    assert b.profile.height_mm == pytest.approx(45.0, abs=1.5 * S)
    assert b.profile.base_width_mm == pytest.approx(150.0, abs=2 * S)
    with pytest.raises(InputError, match="exactly one scale"):
        photo_profile(path)
    with pytest.raises(InputError, match="exactly one scale"):
        photo_profile(path, base_diameter_mm=150.0, mm_per_px=S)


def test_formats_and_bit_depths_agree(tmp_path):
    fn = gaussian_profile(45.0, 70.0)
    img = render_photo(fn, small_scene(seed=5, noise=0.0))
    save_photo(tmp_path / "a.png", img)
    iio.imwrite(tmp_path / "b.tif", (img.astype(np.uint16) * 257))          # 16-bit TIFF
    iio.imwrite(tmp_path / "c.png", (0.299 * img[..., 0] + 0.587 * img[..., 1]
                                     + 0.114 * img[..., 2]).round().astype(np.uint8))  # grey
    angles = [gaussian_aor(photo_profile(tmp_path / n, base_diameter_mm=150.0).profile).angle_deg
              for n in ("a.png", "b.tif", "c.png")]
    assert max(angles) - min(angles) < 0.05
    assert abs(angles[0] - gaussian_angle_deg(45.0, 70.0)) < 0.5


def test_given_threshold(tmp_path):
    fn = gaussian_profile(45.0, 70.0)
    save_photo(tmp_path / "a.png", render_photo(fn, small_scene(seed=6)))
    pp = photo_profile(tmp_path / "a.png", base_diameter_mm=150.0, threshold=110)
    assert pp.threshold == pytest.approx(110 / 255)
    assert abs(gaussian_aor(pp.profile).angle_deg - gaussian_angle_deg(45.0, 70.0)) < 0.5


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_bundled_examples_match_their_answers(name):
    info = json.loads((EXAMPLES_DIR / (Path(name).stem + ".json")).read_text())
    scale = ({"base_diameter_mm": info["base_diameter_mm"]} if info["base_diameter_mm"]
             else {"mm_per_px": info["mm_per_px"]})
    pp = photo_profile(EXAMPLES_DIR / name, **scale)
    assert pp.tilt_deg == pytest.approx(info["tilt_deg"], abs=0.1)
    single = gaussian_aor(pp.profile)
    flanks = gaussian_aor(pp.profile, per_flank=True)
    ans = info["answer"]
    assert abs(single.angle_deg - ans["gaussian"]["angle_deg"]) < 0.5
    assert abs(flanks.left_deg - ans["per_flank"]["left_deg"]) < 0.5
    assert abs(flanks.right_deg - ans["per_flank"]["right_deg"]) < 0.5


def _write(tmp_path, name, arr):
    p = tmp_path / name
    iio.imwrite(p, arr)
    return p


@pytest.mark.parametrize("kind", ["blank", "black", "uniform_noise", "gaussian_noise"])
def test_no_heap_is_an_input_error(tmp_path, kind):
    rng = np.random.default_rng(0)
    arr = {"blank": np.full((300, 400), 230, np.uint8),
           "black": np.zeros((300, 400, 3), np.uint8),
           "uniform_noise": rng.integers(0, 256, (300, 400), dtype=np.uint8),
           "gaussian_noise": np.clip(rng.normal(128, 40, (300, 400, 3)), 0, 255).astype(np.uint8),
           }[kind]
    with pytest.raises(InputError, match="no heap found"):
        photo_profile(_write(tmp_path, f"{kind}.png", arr), base_diameter_mm=150.0)


def test_not_an_image_and_missing_file(tmp_path):
    txt = tmp_path / "notes.png"
    txt.write_text("this is not a picture\n")
    with pytest.raises(InputError, match="not an image"):
        photo_profile(txt, base_diameter_mm=150.0)
    with pytest.raises(InputError, match="no such file"):
        photo_profile(tmp_path / "missing.jpg", base_diameter_mm=150.0)
    with pytest.raises(InputError, match="directory"):
        photo_profile(tmp_path, base_diameter_mm=150.0)


def test_heap_cut_by_the_frame_cannot_use_base_diameter(tmp_path):
    fn = gaussian_profile(45.0, 70.0)
    img = render_photo(fn, small_scene(seed=7))
    save_photo(tmp_path / "cut.png", img[:, 150:])            # left foot outside the frame
    with pytest.raises(InputError, match="left"):
        photo_profile(tmp_path / "cut.png", base_diameter_mm=150.0)
    photo_profile(tmp_path / "cut.png", mm_per_px=S)           # a given scale still works


@pytest.mark.parametrize("eps", [0.0, 1e-8, -1e-8])
def test_example_generator_reproduces_bundled_answer(tmp_path, eps):
    # field by field: the answer's floats come from arctan/exp and differ in their last bits
    # from one CPU to another; eps shows the comparison tolerates 1e-8 (approx_json.py)
    from demcal.aor.examples import make_example_photos

    make_example_photos(tmp_path, names=["replicate_1.jpg"])
    new = json.loads((tmp_path / "replicate_1.json").read_text())
    old = json.loads((EXAMPLES_DIR / "replicate_1.json").read_text())
    assert_json_close(perturbed(new, eps), old)
    a = iio.imread(tmp_path / "replicate_1.jpg").astype(int)
    b = iio.imread(EXAMPLES_DIR / "replicate_1.jpg").astype(int)
    assert np.abs(a - b).mean() < 1.0


def test_dark_disc_joins_the_silhouette_and_gives_the_base(tmp_path):
    # a disc as dark as the heap: the base line is the disc's underside, the angle unchanged
    fn = gaussian_profile(45.0, 70.0)
    save_photo(tmp_path / "d.jpg", render_photo(fn, small_scene(tilt_deg=4.0, seed=9, dark_disc=True)))
    pp = photo_profile(tmp_path / "d.jpg", base_diameter_mm=153.0)     # disc + its 1.5 mm lips
    assert pp.tilt_deg == pytest.approx(4.0, abs=0.1)
    fit = gaussian_aor(pp.profile, per_flank=True)
    expected = gaussian_angle_deg(45.0, 70.0)
    assert abs(fit.left_deg - expected) < 0.5 and abs(fit.right_deg - expected) < 0.5


def test_camera_jpeg_with_exif_orientation(tmp_path):
    # a camera held sideways stores the pixels rotated and an EXIF orientation tag (6)
    from PIL import Image

    img = render_photo(gaussian_profile(45.0, 70.0), small_scene(seed=8))
    exif = Image.Exif()
    exif[0x0112] = 6
    Image.fromarray(np.rot90(img, 1)).save(tmp_path / "cam.jpg", exif=exif, quality=90)
    pp = photo_profile(tmp_path / "cam.jpg", base_diameter_mm=150.0)
    assert pp.shape == img.shape[:2]
    assert abs(gaussian_aor(pp.profile).angle_deg - gaussian_angle_deg(45.0, 70.0)) < 0.5


@pytest.mark.skipif(not hasattr(__import__("os"), "geteuid") or __import__("os").geteuid() == 0,
                    reason="root reads any file")
def test_unreadable_file(tmp_path):
    fn = gaussian_profile(45.0, 70.0)
    p = tmp_path / "locked.png"
    save_photo(p, render_photo(fn, small_scene(seed=1)))
    p.chmod(0)
    try:
        with pytest.raises(InputError, match="cannot read"):
            photo_profile(p, base_diameter_mm=150.0)
    finally:
        p.chmod(0o644)


def test_given_base_row(tmp_path):
    fn = gaussian_profile(45.0, 70.0)
    sc = small_scene(seed=10)
    save_photo(tmp_path / "a.png", render_photo(fn, sc))
    pp = photo_profile(tmp_path / "a.png", mm_per_px=S, base_row=sc.origin[1])
    assert pp.tilt_deg == 0.0
    assert pp.profile.height_mm == pytest.approx(45.0, abs=1.5 * S)


def test_given_tilt_equals_measured(tmp_path):
    fn = gaussian_profile(45.0, 70.0)
    save_photo(tmp_path / "t.png", render_photo(fn, small_scene(tilt_deg=3.0, seed=12)))
    measured = photo_profile(tmp_path / "t.png", mm_per_px=S)
    given = photo_profile(tmp_path / "t.png", mm_per_px=S, tilt_deg=3.0)
    assert given.tilt_deg == pytest.approx(3.0)
    assert given.profile.height_mm == pytest.approx(measured.profile.height_mm, abs=S)
    assert gaussian_aor(given.profile).angle_deg == pytest.approx(
        gaussian_aor(measured.profile).angle_deg, abs=0.05)


def test_answer_comparison_catches_a_real_difference():
    # the tolerance is there, and it is not so loose that a wrong answer passes
    from approx_json import json_mismatches

    old = json.loads((EXAMPLES_DIR / "replicate_1.json").read_text())
    assert json_mismatches(perturbed(old, 1e-8), old) == []
    assert json_mismatches(perturbed(old, 1e-4), old)            # 1e-4 deg is a real change
    changed = json.loads(json.dumps(old))
    changed["model"] = "cone"
    assert json_mismatches(changed, old) == [".model: 'cone' != 'gaussian'"]
