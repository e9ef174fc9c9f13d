"""The run helpers every strategy shares: one run spec per point, a batch through the
executor and the store, the named response of a run, why a run has none, and the
fail-fast watch on a simulator that fails (docs/calibrate.md, "A failing simulator").

A strategy (:mod:`demcal.calibrate.strategies.study`, :mod:`demcal.calibrate.strategies.bayes`) builds points
(factor values by *name*) and seeds, hands them to :func:`run_specs` and
:func:`run_specs_batch`, and reads each run's response with :func:`response_of`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from demcal.calibrate.context import RESPONSE, Context, StageRuns
from demcal.calibrate.runner import BatchOutcome, RunSpec, run_batch
from demcal.errors import DemcalError

#: the share of failed runs (after at least :data:`FAIL_MIN_RUNS`) that stops a campaign
FAIL_SHARE = 0.5
FAIL_MIN_RUNS = 6
STDERR_TAIL_LINES = 8


class SimulatorFailed(DemcalError):
    """The simulator failed on every run of the first batch, or on more than the stated share
    of the runs: the campaign stops (verdict ``failed``, exit 2). ``message`` is the first
    failure's; ``stderr_tail`` the last lines of its stderr (when the scene kept one)."""

    def __init__(self, message: str, *, first_error: str, stderr_tail: str | None, failed: int, runs: int):
        super().__init__(message)
        self.first_error = first_error
        self.stderr_tail = stderr_tail
        self.failed = failed
        self.runs = runs


@dataclass
class FailureWatch:
    """Counts the runs that failed (the simulator raised, timed out, wrote garbage: no
    summary), and stops the campaign by the fail-fast rule: every run of the first batch
    failed, or more than ``share`` of at least ``min_runs`` runs did."""

    out: Path
    share: float = FAIL_SHARE
    min_runs: int = FAIL_MIN_RUNS
    runs: int = 0
    failed: int = 0
    batches: int = 0
    first: tuple[str, str] | None = None     # (run key, error) of the first failure

    def add(self, outcome: BatchOutcome) -> None:
        """Count a batch; raise :class:`SimulatorFailed` when the rule says stop."""
        n = len(outcome.results)
        bad = [(k, e) for k, s, e in zip(outcome.keys, outcome.results, outcome.errors) if s is None]
        first_batch = self.batches == 0
        self.batches += 1
        self.runs += n
        self.failed += len(bad)
        if bad and self.first is None:
            self.first = (bad[0][0], bad[0][1] or "error")
        if n and first_batch and len(bad) == n:
            self._stop(f"every run of the first batch failed ({n} of {n})")
        if self.runs >= self.min_runs and self.failed > self.share * self.runs:
            self._stop(f"{self.failed} of {self.runs} runs failed (more than {100 * self.share:g} %)")

    def _stop(self, why: str) -> None:
        key, error = self.first
        tail = stderr_tail(self.out / "runs" / key[:16])
        raise SimulatorFailed(f"the simulator failed: {why}; first failure: {error}",
                              first_error=error, stderr_tail=tail, failed=self.failed, runs=self.runs)


def stderr_tail(run_dir: Path, lines: int = STDERR_TAIL_LINES) -> str | None:
    """The last ``lines`` non-empty lines of a run's ``stderr.txt`` (None when there is none)."""
    p = run_dir / "stderr.txt"
    try:
        with p.open("rb") as fh:
            fh.seek(0, 2)
            size = fh.tell()
            fh.seek(max(0, size - 16384))
            text = fh.read().decode(errors="replace")
    except OSError:
        return None
    kept = [ln.rstrip() for ln in text.splitlines() if ln.strip()][-lines:]
    return "\n".join(kept) if kept else None


def response_of(summary: dict | None, which: str) -> float:
    """The named response of a run's summary (degrees), NaN when missing."""
    if summary is None:
        return math.nan
    v = (summary.get("responses") or {}).get(which) if isinstance(summary.get("responses"), dict) else None
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else math.nan


def poured(summary: dict) -> int:
    """How many spheres the run poured: ``n_inserted`` where the scene reports it (a feed
    stopped by the rim rule pours fewer than ``n_particles``, the most it may feed: the
    paper preset's flowing heaps stop near 15 000 of 60 000), else ``n_particles``."""
    n = summary.get("n_inserted")
    if isinstance(n, int) and not isinstance(n, bool) and n > 0:
        return n
    return int(summary.get("n_particles") or 0)


def is_heap(summary: dict | None, min_fraction: float) -> bool:
    """Did enough of the poured spheres stay on the disc to call it a heap? (Scenes that
    report no sphere counts, e.g. a command's result.json, are taken at their word.)"""
    if summary is None:
        return False
    if "n_particles" not in summary or "n_heap" not in summary:
        return True
    n, n_heap = poured(summary), summary.get("n_heap") or 0
    return n > 0 and n_heap >= min_fraction * n


def why_missing(summary: dict | None, error: str | None, which: str, min_fraction: float,
                derived: str | None = None) -> str | None:
    """Why a run has no ``which`` response (None when it has one); ``derived``: the reason a
    derived response (``profile_rms_mm``) gave, which then decides."""
    if summary is None:
        return f"run failed: {error or 'error'}"
    if not is_heap(summary, min_fraction):
        return (f"no heap: {summary.get('n_heap')} of {poured(summary)} poured spheres stayed "
                f"on the disc (min_heap_fraction {min_fraction:g})")
    from demcal.config.campaign import PROFILE_RESPONSE

    if which == PROFILE_RESPONSE:
        return derived
    if math.isfinite(response_of(summary, which)):
        return None
    refused = summary.get("refused") if isinstance(summary.get("refused"), dict) else {}
    return str(refused.get(which) or f"no {which}")


def run_specs(ctx: Context, points: list[dict[str, float]], seeds: list[int], stage: str,
              sets: list[str] | tuple[str, ...] = (), scene: str | None = None) -> list[RunSpec]:
    """One run spec per point (factor values by *name*) and seed, of ``scene`` (default the
    campaign's) under the condition ``sets``."""
    name = scene or ctx.cfg.scene
    sc = ctx.scene_named(name)
    settings = ctx.settings_for(name)
    key_of = {f.name: f.key for f in ctx.cfg.factors}
    specs = []
    for values, seed in zip(points, seeds):
        config = sc.run_config(settings, ctx.here, {key_of[n]: float(v) for n, v in values.items()},
                               int(seed), sets)
        specs.append(RunSpec(config=config, parameters={**values, "seed": int(seed)}, stage=stage,
                             scene=name))
    return specs


def target_column(t: dict) -> str:
    """The design-table column of a target's response in a campaign of several targets."""
    return f"{t['name']}:{t['response']}"


def run_specs_batch(ctx: Context, specs: list[RunSpec], stage: str) -> BatchOutcome:
    """Run (or look up) a batch; the fail-fast watch counts it (and may stop the campaign)."""
    status = ctx.status
    if status is not None:
        status.planned(len(specs))
    outcome = run_batch(specs, ctx.store, ctx.out / "runs", code_version=ctx.code_version,
                        progress=ctx.progress, description=stage, executor=ctx.executor,
                        on_result=status.on_run if status is not None else None,
                        on_warning=lambda line: ctx.event("warning", line=line))
    if status is not None:
        status.reused(outcome.reused)
    if ctx.failures is not None:
        ctx.failures.add(outcome)
    return outcome


def finite(v) -> float:
    """``v`` as a float when it is a finite real number, else NaN."""
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else math.nan


def run_table(ctx: Context, table: pd.DataFrame, names: list[str], held: dict[str, float],
              stage: str, sets: list[str] | tuple[str, ...] = (),
              targets: list[dict] | None = None) -> StageRuns:
    """Run every row of a design table (its factor columns and ``seed``) through the scene.

    With ``targets`` (a campaign of several targets) every row is run once per distinct
    condition (scene, set) of the targets, and each target's value gets its own column
    (:func:`target_column`); ``aor_deg`` holds the first target's."""
    if targets is not None and len(targets) > 1:
        return _run_table_multi(ctx, table, names, held, stage, targets)
    from demcal.scenes.base import scene_responses, target_response

    cfg = ctx.cfg
    points = [{**held, **{n: float(row[n]) for n in names}} for _, row in table.iterrows()]
    specs = run_specs(ctx, points, [int(s) for s in table["seed"]], stage, sets,
                      scene=(targets[0].get("scene") if targets else None))
    outcome = run_specs_batch(ctx, specs, stage)
    if targets:
        t0 = targets[0]
        response = t0["response"]
        vals = [_target_value(ctx, s, k, t0) for s, k in zip(outcome.results, outcome.keys)]
        scene_resp = _responses_of_scene(ctx, t0.get("scene") or cfg.scene)
    else:
        response = target_response(cfg, cfg.all_targets[0])
        vals = [(response_of(s, response), None) for s in outcome.results]
        scene_resp = scene_responses(cfg)
    t = table.copy()
    t[RESPONSE] = [v if is_heap(s, cfg.min_heap_fraction) else math.nan
                   for (v, _), s in zip(vals, outcome.results)]
    for name in scene_resp:
        t[name] = [response_of(s, name) for s in outcome.results]
    if (targets[0].get("scene") if targets else cfg.scene) == "repose":
        t["r_squared"] = [finite((s or {}).get("aor", {}).get("r_squared")) for s in outcome.results]
        t["stopped_because"] = [s.get("stopped_because") if s else "failed" for s in outcome.results]
        t["n_heap"] = [s.get("n_heap") if s else None for s in outcome.results]
        t["heap"] = [is_heap(s, cfg.min_heap_fraction) for s in outcome.results]
    t["no_response_because"] = [why_missing(s, e, response, cfg.min_heap_fraction, why)
                                for s, e, (_, why) in zip(outcome.results, outcome.errors, vals)]
    t["wall_time_s"] = outcome.timings
    t["run_key"] = [k[:16] for k in outcome.keys]
    t["error"] = outcome.errors
    return StageRuns(table=t, reused=outcome.reused, ran=outcome.ran, failed=outcome.failed,
                     wall_time_s=outcome.wall_time_s)


def _responses_of_scene(ctx: Context, name: str) -> tuple[str, ...]:
    return ctx.responses_for(name)


def _target_value(ctx: Context, summary: dict | None, key: str, t: dict) -> tuple[float, str | None]:
    from demcal.calibrate.conditions import value_of

    return value_of(summary, t, ctx.out / "runs" / key[:16])


def _run_table_multi(ctx: Context, table: pd.DataFrame, names: list[str], held: dict[str, float],
                     stage: str, targets: list[dict]) -> StageRuns:
    from demcal.calibrate.conditions import conditions

    cfg = ctx.cfg
    conds, cond_of = conditions(targets)
    points = [{**held, **{n: float(row[n]) for n in names}} for _, row in table.iterrows()]
    seeds = [int(s) for s in table["seed"]]
    specs = []
    for scene, sets in conds:
        specs += run_specs(ctx, points, seeds, stage, sets, scene=scene)
    outcome = run_specs_batch(ctx, specs, stage)
    m = len(points)
    t = table.copy()
    reasons: list[list[str]] = [[] for _ in range(m)]
    for j, tg in enumerate(targets):
        c = cond_of[j]
        col = []
        for i in range(m):
            s, e, k = outcome.results[c * m + i], outcome.errors[c * m + i], outcome.keys[c * m + i]
            v, why = _target_value(ctx, s, k, tg)
            v = v if is_heap(s, cfg.min_heap_fraction) else math.nan
            col.append(v)
            w = why_missing(s, e, tg["response"], cfg.min_heap_fraction, why)
            if w is not None:
                reasons[i].append(f"{tg['name']}: {w}")
        t[target_column(tg)] = col
        if j == 0:
            t[RESPONSE] = col
    for c, (scene, _) in enumerate(conds):
        label = scene if sum(1 for sc, _ in conds if sc == scene) == 1 else f"{scene}[{c}]"
        for name in _responses_of_scene(ctx, scene):
            t[f"{label}:{name}"] = [response_of(outcome.results[c * m + i], name) for i in range(m)]
    t["no_response_because"] = ["; ".join(r) if r else None for r in reasons]
    t["wall_time_s"] = [sum(finite(outcome.timings[c * m + i]) for c in range(len(conds))) for i in range(m)]
    t["run_key"] = [outcome.keys[i][:16] for i in range(m)]
    t["run_keys"] = [" ".join(outcome.keys[c * m + i][:16] for c in range(len(conds))) for i in range(m)]
    t["error"] = [next((outcome.errors[c * m + i] for c in range(len(conds)) if outcome.errors[c * m + i]), None)
                  for i in range(m)]
    return StageRuns(table=t, reused=outcome.reused, ran=outcome.ran, failed=outcome.failed,
                     wall_time_s=outcome.wall_time_s)


def refused_runs(stage: str, table: pd.DataFrame, names: list[str], out: Path) -> list[dict]:
    """The runs of a stage without a response: factors, the reason, the side-view image."""
    rows = []
    for _, r in table[table["no_response_because"].notna()].iterrows():
        img = out / "runs" / str(r["run_key"]) / "heap_side.png"
        rows.append({"stage": stage, "run_key": r["run_key"], "seed": int(r["seed"]),
                     **{n: float(r[n]) for n in names if n in r},
                     "reason": r["no_response_because"],
                     "image": str(img.relative_to(out)) if img.is_file() else None})
    return rows


def usable(stage: StageRuns, what: str, notes: list[str], response: str = RESPONSE) -> pd.DataFrame:
    """The rows of a stage with a response; a note says how many were left out, and why."""
    ok = stage.table[np.isfinite(stage.table[RESPONSE].to_numpy(dtype=float))]
    lost = len(stage.table) - len(ok)
    if lost:
        notes.append(f"{what}: {lost} of {len(stage.table)} runs gave no {response} (no heap on "
                     "the disc, a refused fit, or a failed run; listed in the report with the "
                     "reason) and were left out of the analysis")
    return ok


def factor_objects(cfg):
    """The campaign's factors as :class:`demcal.doe.Factor` objects."""
    from demcal.doe import Factor

    return [Factor(name=f.name, low=f.low, high=f.high, unit=f.unit, center=f.center, key=f.key)
            for f in cfg.factors]


@dataclass
class BatchBook:
    """Run counts summed over a strategy's batches (``calibration.json`` → ``bookkeeping``)."""

    reused: int = 0
    ran: int = 0
    failed: int = 0
    wall_time_s: float = 0.0
    extra: dict = field(default_factory=dict)

    def add(self, s) -> None:
        for k in ("reused", "ran", "failed", "wall_time_s"):
            setattr(self, k, getattr(self, k) + getattr(s, k))

    def as_dict(self) -> dict:
        return {"reused": self.reused, "ran": self.ran, "failed": self.failed,
                "wall_time_s": self.wall_time_s}
