"""Reuse a campaign's runs across a code change that leaves results as they were.

A run's key holds the code version (a digest of what its scene's runs execute:
:mod:`demcal.calibrate.store.versions`), so after any change there a resumed campaign
reuses none of its runs, even when the change was a refactor. Adoption
checks instead of assuming: the cheapest finished run of each (scene, preset) group of the
older version is run again with this code, and only if every one of them comes back **bit
for bit** the same — every figure of its summary and every array of its ``final_state.npz``
(wall times excepted) — are all that version's finished runs copied under this version's
keys, their folders with them. A pour is chaotic: a change to the arithmetic anywhere in
the step shows up as a different heap, so a reproduced run is a sharp test. It covers only
the code paths those runs took (one run per preset: the rim-stopped feed of the paper
preset is not the quick preset's counted one); ``OUT/adoptions.json`` records what was
reproduced, so a reader can judge.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from demcal.calibrate.runner import RunSpec, run_batch
from demcal.calibrate.store.runstore import RunRecord, RunStore, run_key, version_for

ADOPTIONS_NAME = "adoptions.json"


def _volatile(key: str) -> bool:
    """Summary entries that may differ between two runs of the same arithmetic."""
    return key in ("out_dir", "code_version", "timings") or "wall_time" in key or key.endswith("_per_s")


def first_difference(old, new, path: str = "") -> str | None:
    """Where two run summaries differ (a dotted path and both values), or None when equal
    bit for bit apart from wall times and paths; NaN equals NaN."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new)):
            if _volatile(k):
                continue
            if k not in old or k not in new:
                return f"{path}{k}: only in the {'new' if k in new else 'old'} run"
            d = first_difference(old[k], new[k], f"{path}{k}.")
            if d:
                return d
        return None
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return f"{path.rstrip('.')}: {len(old)} against {len(new)} entries"
        for i, (a, b) in enumerate(zip(old, new)):
            d = first_difference(a, b, f"{path}{i}.")
            if d:
                return d
        return None
    if isinstance(old, float) and isinstance(new, float) and math.isnan(old) and math.isnan(new):
        return None
    if type(old) is not type(new) or old != new:
        return f"{path.rstrip('.')}: {old!r} against {new!r}"
    return None


def state_difference(old_dir: Path, new_dir: Path, name: str = "final_state.npz") -> str | None:
    """Where two runs' final states differ (array by array, exactly), None when equal or
    when the older run kept none."""
    a, b = Path(old_dir) / name, Path(new_dir) / name
    if not a.is_file():
        return None
    if not b.is_file():
        return f"{name}: not written by the new run"
    with np.load(a) as x, np.load(b) as y:
        if sorted(x.files) != sorted(y.files):
            return f"{name}: arrays {sorted(x.files)} against {sorted(y.files)}"
        for k in x.files:
            if x[k].shape != y[k].shape or not np.array_equal(x[k], y[k], equal_nan=x[k].dtype.kind == "f"):
                return f"{name}: {k} differs"
    return None


def scene_of(rec: RunRecord, scenes: list[str]) -> str | None:
    """The scene a stored run was keyed under (its key recomputed for each candidate)."""
    for s in scenes:
        if run_key(rec.config, rec.code_version, scene=s) == rec.key:
            return s
    return None


@dataclass
class Adoption:
    """What an adoption did (``OUT/adoptions.json`` gets one record per attempt)."""

    old_version: str
    new_version: str
    runs: int                                        # finished runs of the older version
    reproduced: list[dict] = field(default_factory=list)
    adopted: int = 0
    ok: bool = False
    reason: str = ""

    def record(self) -> dict:
        return {"old_version": self.old_version, "new_version": self.new_version, "runs": self.runs,
                "reproduced": self.reproduced, "adopted": self.adopted, "ok": self.ok,
                "reason": self.reason, "at_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def current_config(scene: str, config: dict) -> dict:
    """A stored run's config as this code's model resolves it: validated again, so that a
    key added since with a default (``run.settle_probes = []``) is filled in, as the
    campaign's own ``run_config`` now writes it. The reproduction runs this config, so a
    default that changed the run would show there. A scene without a config model (an
    external command) or a config the model refuses is left as stored."""
    from demcal.errors import InputError
    from demcal.scenes.base import get_scene

    try:
        model = get_scene(scene).config_class()
        return model.model_validate(config).model_dump(mode="json")
    # not one of demcal's tests (no config_class), or no longer valid (pydantic's
    # ValidationError is a ValueError): compare it as stored
    except (AttributeError, NotImplementedError, InputError, ValueError, TypeError):
        return config


def older_versions(store: RunStore, version, scenes: list[str]) -> dict[str, list[RunRecord]]:
    """Finished runs of code versions other than this one, by version, less those already
    adopted (their key under this version is done). ``version``: one version, or a callable
    ``(scene, config) → version`` (:func:`~demcal.calibrate.store.runstore.version_for`)."""
    out: dict[str, list[RunRecord]] = {}
    for r in store.records("done"):
        if not r.code_version:
            continue
        s = scene_of(r, scenes)
        if s is None:   # a scene not registered now: its runs can only be reported
            if callable(version) or r.code_version != version:
                out.setdefault(r.code_version, []).append(r)
            continue
        now = version_for(version, s, r.config)
        if r.code_version == now or store.is_done(run_key(current_config(s, r.config), now, scene=s)):
            continue
        out.setdefault(r.code_version, []).append(r)
    return out


def _run_dir(r: RunRecord, runs_dir: Path) -> Path:
    """A stored run's folder: ``runs/<key[:16]>`` of this campaign folder (its stored
    ``out_dir`` may be relative to wherever the campaign was started)."""
    d = runs_dir / r.key[:16]
    return d if d.is_dir() or not r.out_dir else Path(r.out_dir)


def _copy_tree(src: Path, dst: Path) -> None:
    """``src`` to ``dst``, hard links where the file system allows (the files are not
    rewritten), else copies."""
    def link(a, b):
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    if src.is_dir() and not dst.exists():
        shutil.copytree(src, dst, copy_function=link)


def adopt_runs(store: RunStore, runs_dir: Path, version, scenes: list[str], *, executor=None,
               progress: bool = False) -> list[Adoption]:
    """Reproduce, then adopt, the finished runs of each older code version in ``store``.

    Per version: the cheapest run (stored wall time) of every (scene, preset) group is run
    again with this code (``executor``: the campaign's workers, one thread each as before);
    when all are bit-identical (:func:`first_difference`, :func:`state_difference`) every
    finished run of that version is stored again under ``version``'s key, with its folder
    hard-linked to the new key's. Runs whose scene cannot be told are left alone. Nothing is
    adopted when any reproduction differs or fails.
    """
    runs_dir = Path(runs_dir)
    out = []
    for old, recs in sorted(older_versions(store, version, scenes).items()):
        news = sorted({version_for(version, s, r.config) for r in recs
                       if (s := scene_of(r, scenes)) is not None})
        ad = Adoption(old, ", ".join(news) if callable(version) else version, len(recs))
        out.append(ad)
        known = [(r, scene_of(r, scenes)) for r in recs]
        groups: dict[tuple, list[RunRecord]] = {}
        for r, s in known:
            if s is not None:
                groups.setdefault((s, str(r.config.get("preset"))), []).append(r)
        if not groups:
            ad.reason = "no stored run's scene could be told from its key"
            continue
        picks = [(g, min(rs, key=lambda r: (r.wall_time_s if r.wall_time_s is not None else math.inf, r.key)))
                 for g, rs in sorted(groups.items())]
        specs = [RunSpec(config=current_config(g[0], r.config), parameters=r.parameters,
                         stage="adoption check", scene=g[0]) for g, r in picks]
        with tempfile.TemporaryDirectory(prefix=".adopt-", dir=runs_dir.parent) as tmp:
            with RunStore(Path(tmp) / "check.sqlite") as scratch:
                outcome = run_batch(specs, scratch, Path(tmp) / "runs", code_version=version,
                                    progress=progress, description=f"reproducing {len(specs)} run(s)",
                                    executor=executor)
            diffs = []
            for (g, r), summary, err, key in zip(picks, outcome.results, outcome.errors, outcome.keys):
                if summary is None:
                    d = f"the run failed: {err}"
                else:
                    d = first_difference(r.result, summary) or state_difference(
                        _run_dir(r, runs_dir), Path(tmp) / "runs" / key[:16])
                ad.reproduced.append({"key": r.key[:16], "scene": g[0], "preset": g[1],
                                      "stored_wall_time_s": r.wall_time_s,
                                      "wall_time_s": (summary or {}).get("wall_time_s"),
                                      "identical": d is None, "difference": d})
                if d is not None:
                    diffs.append(f"run {r.key[:16]} ({g[0]}, preset {g[1]}): {d}")
        if diffs:
            ad.reason = "not reproduced bit for bit: " + "; ".join(diffs)
            continue
        for r, s in known:
            if s is None:
                continue
            cur = current_config(s, r.config)
            now = version_for(version, s, cur)
            new_key = run_key(cur, now, scene=s)
            if store.is_done(new_key):
                continue
            dst = runs_dir / new_key[:16]
            _copy_tree(_run_dir(r, runs_dir), dst)
            store.mark_done(new_key, r.result or {}, wall_time_s=r.wall_time_s, parameters=r.parameters,
                            config=cur, code_version=now, stage=r.stage, out_dir=str(dst))
            ad.adopted += 1
        ad.ok = True
        ad.reason = (f"{len(picks)} run(s) reproduced bit for bit "
                     f"({', '.join(f'{g[0]} {g[1]}' for g, _ in picks)}); {ad.adopted} adopted")
    return out


def write_adoptions(out_dir: Path, adoptions: list[Adoption]) -> None:
    """Append the attempts to ``OUT/adoptions.json`` (written atomically)."""
    import json

    from demcal.jsonio import write_json

    path = Path(out_dir) / ADOPTIONS_NAME
    try:
        before = json.loads(path.read_text())
    except (OSError, ValueError):
        before = []
    write_json(path, [*(before if isinstance(before, list) else []), *(a.record() for a in adoptions)])
