"""Particles far apart (issue 26): the neighbour grid must not wrap its cell count.

``demcal simulate`` with two small spheres 1 km apart raised ``ValueError: negative
dimensions not allowed``: the grid over their bounding box, with a sub-millimetre cut-off,
had more than 2^63 cells on the first try and the integer product of the three counts
wrapped to a negative number, which passed the "at most this many cells" test.
"""

from __future__ import annotations

import json
import math

import numpy as np

from cli_helpers import run
from demcal.dem.neighbors import MIN_GRID_CELLS, grid_for

R = 1.0e-4                      # m: a 0.2 mm sphere, cut-off about 0.25 mm
KM = 1000.0 / math.sqrt(3.0)    # per axis: the two centres are 1 km apart


def test_grid_for_two_particles_a_km_apart_has_a_sane_cell_count():
    x = np.array([[0.0, 0.0, 0.0], [KM, KM, KM]])
    cut = 2.25 * R
    lo, size, dims = grid_for(x, np.ones(2, bool), cut, 64)
    assert np.all(dims >= 1)
    n_cells = math.prod(int(d) for d in dims)
    assert 0 < n_cells <= MIN_GRID_CELLS
    assert size >= cut
    # the grid covers both particles: the far one falls in the last cell on every axis
    assert np.all(np.floor((x[1] - lo) / size) == dims - 1)
    np.testing.assert_array_equal(lo, x[0])


SCENE = f"""
[simulation]
t_end = 2.0e-3
dt_rayleigh_fraction = 0.1
output_every = 1.0e-3

[[materials]]
name = "soil"
density = 1500.0
shear_modulus = 1.0e6
poisson = 0.3

[[interactions]]
pair = ["soil", "soil"]
restitution = 0.5
static_friction = 0.5
rolling_friction = 0.0

[[particles]]
material = "soil"
radius = {R}
position = [0.0, 0.0, 0.0]

[[particles]]
material = "soil"
radius = {R}
position = [{KM!r}, {KM!r}, {KM!r}]
velocity = [1.0, 0.0, 0.0]
"""


def test_simulate_two_particles_a_km_apart(tmp_path, capsys, monkeypatch):
    scene = tmp_path / "far.toml"
    scene.write_text(SCENE)
    out = tmp_path / "out"
    code, _, err = run(["simulate", scene, "--out", out, "--no-progress"], capsys, monkeypatch)
    assert code == 0, err
    result = json.loads((out / "result.json").read_text())
    assert result["n_particles"] == 2 and result["n_removed"] == 0
    with np.load(out / "trajectory.npz") as tr:
        t, x = tr["t"], tr["x"]
    # free flight, nothing touches: velocity-Verlet is exact for constant acceleration, up
    # to one rounding of x += v dt per step (at most an ulp of |x| each)
    g = 9.81
    t_end = float(t[-1])
    steps = int(result["steps"])
    assert t_end >= 2.0e-3 - 1e-12 and steps > 100
    np.testing.assert_allclose(x[-1, 0], [0.0, 0.0, -0.5 * g * t_end**2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(x[-1, 1], [KM + 1.0 * t_end, KM, KM - 0.5 * g * t_end**2],
                               rtol=0, atol=steps * float(np.spacing(KM)))
