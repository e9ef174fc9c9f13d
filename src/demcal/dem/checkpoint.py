"""Checkpoints: the complete state of a simulation to a file and back.

One job: :meth:`Checkpoints.save_checkpoint` writes everything a run needs to continue
(particle arrays, neighbour lists, contact histories, the pending half of a fused step,
materials, interactions, walls, the contact model) through :mod:`demcal.dem.io`, and
:meth:`Checkpoints.load_checkpoint` rebuilds a :class:`~demcal.dem.simulation.Simulation`
from it that continues bit for bit as the uninterrupted run.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import TypeVar

import numpy as np

from demcal.dem import io as dem_io
from demcal.dem import slots
from demcal.dem.forces import PAIR_CONSTANTS
from demcal.dem.materials import InteractionPair, Material
from demcal.dem.placement import OVERLAP_TOLERANCE
from demcal.dem.sleep import SleepRule
from demcal.dem.motion import WallMotions, motion_from_dict
from demcal.dem.walls import WallArrays
from demcal.errors import InputError

_S = TypeVar("_S", bound="Checkpoints")
#: Version of the checkpoint layout; a file of another version is refused.
CHECKPOINT_VERSION = 2


class Checkpoints:
    """Saving and loading a :class:`~demcal.dem.simulation.Simulation` (a part of it)."""

    def save_checkpoint(self, path) -> None:
        """Write the complete state (incl. neighbour lists and contact history) to ``path``."""
        wa = self._wa
        arrays = {
            "x": self._x, "v": self._v, "w": self._w, "acc": self._acc, "alpha": self._alpha,
            "radius": self._radius, "mass": self._mass, "inertia": self._inertia,
            "mat": self._mat, "fixed": self._fixed, "active": self._active, "ids": self._ids,
            "asleep": self._asleep, "quiet": self._quiet,
            "x_ref": self._x_ref, "start": self._start, "pi": self._pi, "pj": self._pj,
            "hist": self._hist, "wstart": self._wstart, "welem": self._welem,
            "whist": self._whist, "table": self._table, "gravity": self.gravity,
            "domain_lo": self._domain_lo, "domain_hi": self._domain_hi,
            "wall_kind": wa.kind, "wall_params": wa.params, "wall_material": wa.material,
            "wall_wall": wa.wall, "wall_bounds": wa.bounds,
        }
        motions = self._motions
        if motions is not None:
            arrays.update(wall_motion=wa.motion, wall_base_params=motions.base_params,
                          wall_base_bounds=motions.base_bounds)
        meta = {
            "version": CHECKPOINT_VERSION,
            "wall_motions": None if motions is None else motions.to_meta(),
            "wall_motion_ref": (None if motions is None
                                else [d.tolist() for d in motions._d_ref]),
            "materials": [asdict(m) for m in self.materials],
            "interactions": [asdict(ip) for ip in self.interactions],
            "dt": self.dt, "skin": self.skin, "rolling_model": self.rolling_model,
            "contact": asdict(self.contact),
            "rolling_damping": self.rolling_damping, "speed_limit": self.speed_limit,
            "cell_order": self.cell_order, "cell_order_auto": self._cell_order_auto,
            "pending": None if self._pending is None else [float(self._pending[0]),
                                                           float(self._pending[1]),
                                                           int(self._pending[2]),
                                                           int(self._pending[3])],
            "step_count": self.step_count, "n_removed": self.n_removed, "n_ids": self._n_ids,
            "overlap_tolerance": (self.overlap_tolerance if math.isfinite(self.overlap_tolerance)
                                  else "inf"),
            "n_rebuilds": self.n_rebuilds, "rayleigh_time_step": self.rayleigh_time_step,
            "contact_time_note": self.contact_time_note,
            "sleep": None if self.sleep is None else asdict(self.sleep),
            "sleep_counts": dict(self.sleep_counts),
        }
        dem_io.save_checkpoint(path, arrays, meta)
        self.last_checkpoint = Path(path)

    @classmethod
    def load_checkpoint(cls: type[_S], path) -> _S:
        """Rebuild a simulation from :meth:`save_checkpoint`; it continues identically."""
        arrays, meta = dem_io.load_checkpoint(path)
        if meta.get("version") != CHECKPOINT_VERSION:
            raise InputError(f"{path}: unsupported checkpoint version {meta.get('version')!r} "
                             f"(this demcal writes version {CHECKPOINT_VERSION}; rerun the run)")
        self = cls.__new__(cls)
        self.materials = [Material(**m) for m in meta["materials"]]
        self.interactions = [InteractionPair(**{**ip, "materials": tuple(ip["materials"])})
                             for ip in meta["interactions"]]
        self._mat_index = {m.name: k for k, m in enumerate(self.materials)}
        self.rolling_damping = float(meta["rolling_damping"])
        self._set_contact(slots.ContactModel(**meta["contact"]), None, None)
        self.gravity = arrays["gravity"]
        self._walls = []
        wa = WallArrays(kind=arrays["wall_kind"], params=arrays["wall_params"],
                        material=arrays["wall_material"], wall=arrays["wall_wall"],
                        bounds=arrays["wall_bounds"], motion=arrays.get("wall_motion"))
        motions = None
        if meta.get("wall_motions"):
            motions = WallMotions(wa, [(w, motion_from_dict(d)) for w, d in meta["wall_motions"]])
            motions.base_params = np.array(arrays["wall_base_params"])
            motions.base_bounds = np.array(arrays["wall_base_bounds"])
            motions._d_ref = [np.array(d, dtype=np.float64) for d in meta["wall_motion_ref"]]
        state = {k: np.ascontiguousarray(arrays[k]) for k in
                 ("x", "v", "w", "acc", "alpha", "radius", "mass", "inertia", "mat",
                  "fixed", "active", "ids")}
        for k in ("asleep", "quiet"):           # absent from checkpoints before sleeping
            if k in arrays:
                state[k] = np.ascontiguousarray(arrays[k])
        self.rayleigh_time_step = float(meta["rayleigh_time_step"])
        self.contact_time_note = meta.get("contact_time_note")
        self._init_common(state, arrays["table"], wa, dt=meta["dt"], skin=meta["skin"],
                          domain_lo=arrays["domain_lo"], domain_hi=arrays["domain_hi"],
                          speed_limit=meta["speed_limit"], cell_order=bool(meta["cell_order"]),
                          motions=motions,
                          sleep=SleepRule(**meta["sleep"]) if meta.get("sleep") else None)
        self.sleep_counts.update(meta.get("sleep_counts", {}))
        pend = meta.get("pending")
        self._pending = None if pend is None else (pend[0], pend[1], int(pend[2]), int(pend[3]))
        self.step_count = int(meta["step_count"])
        self.n_removed = int(meta["n_removed"])
        self._n_ids = int(meta.get("n_ids", self._x.shape[0]))
        self._cell_order_auto = bool(meta.get("cell_order_auto", False))
        self.overlap_tolerance = float(meta.get("overlap_tolerance", OVERLAP_TOLERANCE))  # "inf" too
        self.n_rebuilds = int(meta["n_rebuilds"])
        self._x_ref = np.ascontiguousarray(arrays["x_ref"])
        self._start = arrays["start"]
        self._pi = arrays["pi"]
        self._pj = arrays["pj"]
        self._hist = np.ascontiguousarray(arrays["hist"])
        self._wstart = arrays["wstart"]
        self._welem = arrays["welem"]
        self._whist = np.ascontiguousarray(arrays["whist"])
        with self._threads(None):
            self._pre = self._kernels.pair_prepare(
                self._pi, self._pj, self._radius, self._mass, self._inertia, self._mat,
                self._table, self._models, np.full((len(self._pi), PAIR_CONSTANTS), np.nan))
            self._prepare_walls()
        self._new_pair_results(len(self._pi))
        self.last_checkpoint = Path(path)
        return self
