"""Simulation output: trajectory ``.npz``, VTU series for ParaView, checkpoints, ``result.json``.

* ``trajectory.npz``: ``t`` (T,), ``x``, ``v``, ``omega`` (T, N, 3) and ``radius`` (N,), SI
  units; a particle removed from the domain is NaN from then on. Frames are spooled to disk
  while the run goes, so a long run does not hold its trajectory in memory.
* ``vtk/particles_00000.vtu`` … and ``vtk/particles.pvd``: one VTU (unstructured grid of
  vertices) per frame with point data ``radius``, ``velocity``, ``angular_velocity`` and
  ``id`` (the particle's index, stable over the run); removed particles are left out. The
  ``.pvd`` collection gives ParaView the simulated time of each file; it is rewritten after
  each frame, so the series of a run that stopped early still opens.
* Checkpoints: one ``.npz`` holding the state arrays and a JSON metadata record, written to a
  temporary file and renamed, so a crash never leaves a half-written checkpoint.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from demcal.errors import InputError
from demcal.jsonio import dumps, temp_beside, write_json

__all__ = ["TrajectoryWriter", "save_checkpoint", "load_checkpoint", "write_result_json"]

_META_KEY = "__meta_json__"
_FIELDS = ("x", "v", "omega")


def write_result_json(path, result: dict) -> None:
    """Write ``result`` as strict JSON (NaN/inf become null), atomically.

    Numpy scalars and arrays are converted to plain numbers and lists
    (:func:`demcal.jsonio.write_json`).
    """
    write_json(path, result)


def save_checkpoint(path, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Save state ``arrays`` and a JSON-serialisable ``meta`` record to one ``.npz``, atomically.

    The file is written to a temporary name in the same directory and renamed over ``path``,
    so the previous checkpoint stays intact until the new one is complete.
    """
    path = Path(path)
    if _META_KEY in arrays:
        raise InputError(f"checkpoint array name {_META_KEY!r} is reserved")
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in payload.items():
        if v.dtype == object:
            raise InputError(f"checkpoint array {k!r} has dtype object; use numeric arrays")
    payload[_META_KEY] = np.frombuffer(dumps(meta).encode("utf-8"), dtype=np.uint8)
    tmp = temp_beside(path)
    try:
        with tmp.open("wb") as fh:
            np.savez(fh, **payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def load_checkpoint(path) -> tuple[dict[str, np.ndarray], dict]:
    """Read a checkpoint written by :func:`save_checkpoint`: ``(arrays, meta)``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such checkpoint file")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError):
        raise InputError(f"{path}: not a readable checkpoint (.npz) file") from None
    raw = arrays.pop(_META_KEY, None)
    if raw is None:
        raise InputError(f"{path}: not a demcal checkpoint (no metadata record)")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise InputError(f"{path}: checkpoint metadata is corrupt") from None
    return arrays, meta


def remove_stale_spools(out_dir) -> list[Path]:
    """Remove what a run killed outright (SIGKILL, a power cut) left in ``out_dir``: its
    ``.trajectory.*`` spool folder and the ``.trajectory.npz.*.tmp`` / ``.particles.pvd.*.tmp``
    temporaries. One run writes one folder, so any of them found at a start is stale."""
    out_dir = Path(out_dir)
    gone = []
    for pattern in (".trajectory.*", ".trajectory.npz.*.tmp", "vtk/.particles.pvd.*.tmp"):
        for p in out_dir.glob(pattern):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            gone.append(p)
    return gone


def _as_frame(a, n: int, what: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != (n, 3):
        raise ValueError(f"{what} must have shape ({n}, 3), got {arr.shape}")
    return arr


class TrajectoryWriter:
    """Collects frames of a run and writes ``trajectory.npz`` and a VTU series.

    Parameters
    ----------
    out_dir
        Output directory (created).
    radius
        (N,) particle radii, m; N is fixed for the run (removed particles become NaN).
    vtu
        Also write ``out_dir/vtk/particles_XXXXX.vtu`` per frame and ``particles.pvd``.

    Use as a context manager or call :meth:`close` at the end; frames appended after
    :meth:`close` are an error.
    """

    def __init__(self, out_dir, radius: np.ndarray, *, vtu: bool = True):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.radius = np.array(radius, dtype=np.float64).reshape(-1)
        self.n = self.radius.size
        self.vtu = vtu
        self.times: list[float] = []
        remove_stale_spools(self.out_dir)
        self._spool = Path(tempfile.mkdtemp(prefix=".trajectory.", dir=self.out_dir))
        self._files = {k: (self._spool / f"{k}.f64").open("wb") for k in _FIELDS}
        self._closed = False
        if vtu:
            self.vtk_dir = self.out_dir / "vtk"
            self.vtk_dir.mkdir(exist_ok=True)
            self._vtu_names: list[str] = []

    @property
    def n_frames(self) -> int:
        return len(self.times)

    def append(self, t: float, x, v, omega) -> None:
        """Add the frame at simulated time ``t`` (s): full (N, 3) arrays, NaN rows for removed particles."""
        if self._closed:
            raise RuntimeError("TrajectoryWriter is closed")
        frames = {
            "x": _as_frame(x, self.n, "x"),
            "v": _as_frame(v, self.n, "v"),
            "omega": _as_frame(omega, self.n, "omega"),
        }
        for k in _FIELDS:
            self._files[k].write(np.ascontiguousarray(frames[k]).tobytes())
        self.times.append(float(t))
        if self.vtu:
            self._write_vtu(float(t), frames)

    def _write_vtu(self, t: float, frames: dict[str, np.ndarray]) -> None:
        import meshio

        x = frames["x"]
        alive = np.all(np.isfinite(x), axis=1)
        ids = np.nonzero(alive)[0]
        name = f"particles_{len(self._vtu_names):05d}.vtu"
        mesh = meshio.Mesh(
            points=x[alive],
            cells=[("vertex", np.arange(ids.size, dtype=np.int64).reshape(-1, 1))],
            point_data={
                "radius": self.radius[alive],
                "velocity": frames["v"][alive],
                "angular_velocity": frames["omega"][alive],
                "id": ids.astype(np.int64),
            },
        )
        # (A frame with every particle removed is a valid VTU of 0 points, which ParaView
        # opens; meshio's own reader cannot read empty arrays back.)
        mesh.write(self.vtk_dir / name, file_format="vtu", binary=True)
        self._vtu_names.append(name)
        self._write_pvd()

    def _write_pvd(self) -> None:
        lines = [
            '<?xml version="1.0"?>',
            '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
            "  <Collection>",
        ]
        for t, name in zip(self.times, self._vtu_names):
            lines.append(
                f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(name)}/>'
            )
        lines += ["  </Collection>", "</VTKFile>", ""]
        path = self.vtk_dir / "particles.pvd"
        tmp = temp_beside(path)
        try:
            tmp.write_text("\n".join(lines), encoding="utf-8")
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)

    def close(self) -> Path:
        """Write ``out_dir/trajectory.npz`` (atomically) and return its path. Idempotent."""
        path = self.out_dir / "trajectory.npz"
        if self._closed:
            return path
        self._closed = True
        for fh in self._files.values():
            fh.close()
        try:
            t = np.asarray(self.times, dtype=np.float64)
            shape = (t.size, self.n, 3)
            data = {}
            for k in _FIELDS:
                f = self._spool / f"{k}.f64"
                if t.size and self.n:
                    data[k] = np.memmap(f, dtype=np.float64, mode="r", shape=shape)
                else:
                    data[k] = np.empty(shape)
            tmp = temp_beside(path)
            try:
                with tmp.open("wb") as fh:
                    np.savez(fh, t=t, radius=self.radius, **data)
                os.replace(tmp, path)
            finally:
                tmp.unlink(missing_ok=True)
            del data  # release the memory maps before the spool directory is removed
        finally:
            shutil.rmtree(self._spool, ignore_errors=True)
        return path

    def __enter__(self) -> "TrajectoryWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
