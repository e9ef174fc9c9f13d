"""Trajectory, VTU series, checkpoint and result.json output of the engine."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from demcal.dem.io import TrajectoryWriter, load_checkpoint, save_checkpoint, write_result_json
from demcal.errors import InputError


def frames(n, t_count, seed=0):
    rng = np.random.default_rng(seed)
    return [(0.1 * k, *rng.normal(size=(3, n, 3))) for k in range(t_count)]


def test_trajectory_npz_and_vtu_series(tmp_path):
    n = 5
    radius = np.linspace(1e-3, 2e-3, n)
    data = frames(n, 4)
    data[2][1][3] = np.nan  # particle 3 removed from frame 2 on
    data[3][1][3] = np.nan
    data[2][2][3] = np.nan
    data[3][2][3] = np.nan
    data[2][3][3] = np.nan
    data[3][3][3] = np.nan
    with TrajectoryWriter(tmp_path / "out", radius) as w:
        for t, x, v, om in data:
            w.append(t, x, v, om)
        assert w.n_frames == 4
    traj = np.load(tmp_path / "out" / "trajectory.npz")
    assert sorted(traj.files) == ["omega", "radius", "t", "v", "x"]
    np.testing.assert_array_equal(traj["t"], [0.0, 0.1, 0.2, 0.30000000000000004])
    assert traj["x"].shape == (4, n, 3)
    for k, (t, x, v, om) in enumerate(data):
        np.testing.assert_array_equal(traj["x"][k], x)
        np.testing.assert_array_equal(traj["v"][k], v)
        np.testing.assert_array_equal(traj["omega"][k], om)
    assert np.isnan(traj["x"][3, 3]).all()
    np.testing.assert_array_equal(traj["radius"], radius)
    # No spool left behind.
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["trajectory.npz", "vtk"]

    vtk = tmp_path / "out" / "vtk"
    pvd = ET.parse(vtk / "particles.pvd").getroot()
    sets = pvd.findall("./Collection/DataSet")
    assert [float(s.get("timestep")) for s in sets] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    for k, s in enumerate(sets):
        mesh = meshio.read(vtk / s.get("file"))
        t, x, v, om = data[k]
        alive = np.isfinite(x).all(axis=1)
        np.testing.assert_allclose(mesh.points, x[alive])
        np.testing.assert_allclose(mesh.point_data["radius"], radius[alive])
        np.testing.assert_allclose(mesh.point_data["velocity"], v[alive])
        np.testing.assert_allclose(mesh.point_data["angular_velocity"], om[alive])
        np.testing.assert_array_equal(mesh.point_data["id"], np.nonzero(alive)[0])
    assert len(meshio.read(vtk / sets[3].get("file")).points) == n - 1


def test_trajectory_without_vtu_and_wrong_shapes(tmp_path):
    w = TrajectoryWriter(tmp_path, np.ones(2), vtu=False)
    with pytest.raises(ValueError, match=r"\(2, 3\)"):
        w.append(0.0, np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
    w.append(0.0, np.zeros((2, 3)), np.ones((2, 3)), np.zeros((2, 3)))
    path = w.close()
    assert w.close() == path  # idempotent
    assert not (tmp_path / "vtk").exists()
    with np.load(path) as traj:
        assert traj["v"].shape == (1, 2, 3)
    with pytest.raises(RuntimeError):
        w.append(1.0, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))


def test_empty_trajectory(tmp_path):
    path = TrajectoryWriter(tmp_path, np.ones(3), vtu=False).close()
    with np.load(path) as traj:
        assert traj["x"].shape == (0, 3, 3) and traj["t"].shape == (0,)


def test_checkpoint_roundtrip_is_exact(tmp_path):
    rng = np.random.default_rng(5)
    arrays = {
        "position": rng.normal(size=(10, 3)),
        "history": rng.normal(size=(7, 3)).astype(np.float64),
        "pairs": rng.integers(0, 10, size=(7, 2)),
        "fixed": rng.random(10) > 0.5,
    }
    meta = {"time": 0.1 + 0.2, "step": np.int64(12), "dt": np.float64(1e-7), "name": "x"}
    path = tmp_path / "sub" / "ckpt.npz"
    save_checkpoint(path, arrays, meta)
    got, got_meta = load_checkpoint(path)
    assert sorted(got) == sorted(arrays)
    for k in arrays:
        np.testing.assert_array_equal(got[k], arrays[k])
        assert got[k].dtype == arrays[k].dtype
    assert got_meta == {"time": 0.1 + 0.2, "step": 12, "dt": 1e-7, "name": "x"}
    # Overwrite in place; no temporary files remain.
    save_checkpoint(path, {"position": np.zeros(1)}, {"time": 1.0})
    assert load_checkpoint(path)[1] == {"time": 1.0}
    assert [p.name for p in path.parent.iterdir()] == ["ckpt.npz"]


def test_checkpoint_failure_keeps_the_old_file(tmp_path):
    path = tmp_path / "ckpt.npz"
    save_checkpoint(path, {"a": np.arange(3)}, {"ok": True})
    with pytest.raises(TypeError):
        save_checkpoint(path, {"a": np.arange(4)}, {"bad": object()})
    arrays, meta = load_checkpoint(path)
    np.testing.assert_array_equal(arrays["a"], np.arange(3))
    assert meta == {"ok": True}
    assert [p.name for p in tmp_path.iterdir()] == ["ckpt.npz"]


def test_bad_checkpoint_files(tmp_path):
    with pytest.raises(InputError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a readable checkpoint"):
        load_checkpoint(junk)
    plain = tmp_path / "plain.npz"
    np.savez(plain, a=np.zeros(2))
    with pytest.raises(InputError, match="no metadata"):
        load_checkpoint(plain)


def test_result_json_is_strict_json(tmp_path):
    path = tmp_path / "result.json"
    write_result_json(
        path,
        {"steps": np.int64(3), "wall_time_s": np.float32(0.5), "ke": float("nan"),
         "v": np.array([1.0, np.inf]), "ok": np.bool_(True)},
    )
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"steps": 3, "wall_time_s": 0.5, "ke": None, "v": [1.0, None],
                                "ok": True}
