"""Hostile inputs to the photo and particle verbs (issue 26, the photo side): each is one
`error:` line and exit 2, quickly — no traceback, no runaway, no hang, nothing accepted that
is not a photo of a heap."""

import os
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from demcal.aor.synthetic import Scene, gaussian_profile, render_photo, save_photo, sphere_heap
from demcal.errors import InputError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cli_helpers import run  # noqa: E402  (tests/cli_helpers.py)

S = 0.3


def one_line_error(code, err, match):
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert match in lines[0], lines[0]
    assert "Traceback" not in err


@pytest.fixture(scope="module")
def heap_npz(tmp_path_factory):
    c, r = sphere_heap(gaussian_profile(20.0, 35.0), 1.5e-3, 60.0)
    p = tmp_path_factory.mktemp("npz") / "heap.npz"
    np.savez(p, x=c[None], radius=r)
    return p


@pytest.fixture(scope="module")
def good_photo(tmp_path_factory):
    p = tmp_path_factory.mktemp("photo") / "good.png"
    save_photo(p, render_photo(gaussian_profile(45.0, 70.0),
                               Scene(width_px=640, height_px=400, mm_per_px=S, seed=40,
                                     extra={"heap_height_mm": 45.0})))
    return p


@pytest.mark.parametrize("az", ["nan", "0,nan", "inf"])
def test_particles_azimuths_not_finite(az, heap_npz, capsys, monkeypatch):
    code, out, err = run(["aor", "particles", heap_npz, "--azimuths", az], capsys, monkeypatch)
    one_line_error(code, err, "finite")


def test_particles_tiny_pixel_is_refused_before_allocating(heap_npz, capsys, monkeypatch):
    t = time.perf_counter()
    code, out, err = run(["aor", "particles", heap_npz, "--pixel-mm", "1e-6"], capsys,
                         monkeypatch)
    assert time.perf_counter() - t < 20
    one_line_error(code, err, "larger pixel")
    # the library's silhouette raster is guarded the same way
    from demcal.aor.render import silhouette_image

    x = np.load(heap_npz)["x"][0]
    with pytest.raises(InputError, match="larger pixel"):
        silhouette_image(x, np.full(x.shape[0], 1.5e-3), mm_per_px=1e-6)


def test_fifo_device_and_socket_are_not_photos(tmp_path):
    """A FIFO would block the reader for ever: refused from its type, before opening it."""
    import socket

    from demcal.aor.measure import measure_photos

    fifo = tmp_path / "photo.jpg"
    os.mkfifo(fifo)
    sock_path = tmp_path / "s.png"
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    try:
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
        for path, kind in ((fifo, "FIFO"), ("/dev/zero", "device"), (sock_path, "socket")):
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "demcal", "aor", "image", str(path),
                                   "--mm-per-px", "0.3"], capture_output=True, text=True,
                                  timeout=120, env=env)
            assert time.perf_counter() - t < 120
            one_line_error(proc.returncode, proc.stderr, kind)
        # the function a campaign's target photos go through refuses it too, at once
        with pytest.raises(InputError, match="FIFO"):
            measure_photos([fifo], mm_per_px=0.3)
        from demcal.aor.measure import read_particles, read_profile_csv

        with pytest.raises(InputError, match="FIFO"):
            read_profile_csv(fifo)
        with pytest.raises(InputError, match="FIFO"):
            read_particles(fifo)
    finally:
        sock.close()


def test_fully_transparent_png_is_not_a_heap(good_photo, tmp_path, capsys, monkeypatch):
    rgb = iio.imread(good_photo)
    clear = tmp_path / "clear.png"
    iio.imwrite(clear, np.dstack([rgb, np.zeros(rgb.shape[:2], np.uint8)]))   # heap in RGB, α = 0
    code, out, err = run(["aor", "image", clear, "--mm-per-px", S], capsys, monkeypatch)
    one_line_error(code, err, "fully transparent")
    # opaque where the photo is, transparent elsewhere: measured as it shows (over white)
    alpha = np.full(rgb.shape[:2], 255, np.uint8)
    alpha[:40] = 0
    part = tmp_path / "part.png"
    iio.imwrite(part, np.dstack([rgb, alpha]))
    code, out, err = run(["aor", "image", part, "--mm-per-px", S, "--json"], capsys, monkeypatch)
    assert code == 0, err
    from demcal.aor.image import read_image

    flat = read_image(part)
    assert flat.shape == rgb.shape and (flat[:40] == 255).all()


@pytest.mark.parametrize("row", ["1e9", "-50", "400.5"])
def test_base_row_outside_the_image(row, good_photo, capsys, monkeypatch):
    code, out, err = run(["aor", "image", good_photo, "--mm-per-px", S, "--base-row", row],
                         capsys, monkeypatch)
    one_line_error(code, err, "outside the image")
