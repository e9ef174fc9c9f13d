"""Run a batch of AoR-test configs in parallel and record each as it finishes.

One run per core: each worker process runs one repose simulation at a time on one numba
thread (a campaign's parallelism is across runs, which scales perfectly, not inside one
small run). Locally the workers are a :class:`concurrent.futures.ProcessPoolExecutor`
(``spawn`` start method: numba's thread pools do not survive ``fork``); given a Dask
scheduler address, the runs are submitted to that cluster instead. Either way only this
(the parent) process writes the store, once per finished run, so a kill loses at most the
runs in flight.

This module imports nothing heavy at the top: spawned workers import it first and set their
thread count before numba loads.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from demcal.calibrate.store import RunStore, run_key


@dataclass
class RunSpec:
    """One run of a batch: its resolved repose config (``model_dump()``) and labels."""

    config: dict
    parameters: dict                 # factor values and seed (for tables)
    stage: str = ""
    label: str = ""


@dataclass
class BatchOutcome:
    """What a batch gave: one entry per spec, in the specs' order."""

    keys: list[str]
    results: list[dict | None]       # the run's summary (None when it failed)
    errors: list[str | None]
    reused: int = 0                  # finished earlier (store hits)
    ran: int = 0                     # run now
    failed: int = 0
    wall_time_s: float = 0.0
    timings: list[float | None] = field(default_factory=list)


def _worker_init() -> None:
    """Spawned worker: one numba thread (must happen before numba is imported)."""
    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def run_one(config: dict, out_dir: str) -> dict:
    """Run one AoR test (in a worker) and return its JSON-ready summary.

    Also usable on a Dask worker: the numba thread count is set to 1 per call.
    """
    import numba

    numba.set_num_threads(1)
    from demcal.config.repose import ReposeConfig
    from demcal.scenes.repose import result_summary, run_repose

    cfg = ReposeConfig.model_validate(config)
    t0 = time.perf_counter()
    res = run_repose(cfg, out_dir, progress=False)
    summary = result_summary(res)
    summary["wall_time_s"] = time.perf_counter() - t0
    return summary


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_batch(specs: Sequence[RunSpec], store: RunStore, runs_dir: str | Path, *,
              code_version: str, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, description: str = "DEM runs",
              console=None, connect_timeout: float = 10.0, on_result: Callable[[int, dict | None, str | None], None] | None = None
              ) -> BatchOutcome:
    """Run every spec not already done in ``store``; return all results in spec order.

    ``runs_dir/<key[:16]>/`` holds each run's files. ``workers`` defaults to the number of
    cores (local) and is ignored with a ``scheduler`` address (the cluster decides; give it
    one thread per worker, ``dask worker ADDRESS --nthreads 1``, for one run per core).
    Identical specs in one batch run once.
    """
    runs_dir = Path(runs_dir)
    keys = [run_key(s.config, code_version) for s in specs]
    outcome = BatchOutcome(keys=keys, results=[None] * len(specs), errors=[None] * len(specs),
                           timings=[None] * len(specs))
    t0 = time.perf_counter()
    todo: dict[str, list[int]] = {}
    for i, k in enumerate(keys):
        rec = store.get(k)
        if rec is not None and rec.status in ("done", "failed"):
            outcome.results[i] = rec.result
            outcome.errors[i] = rec.error
            outcome.timings[i] = rec.wall_time_s
            outcome.reused += 1
        else:
            todo.setdefault(k, []).append(i)
    if not todo:
        outcome.wall_time_s = time.perf_counter() - t0
        return outcome

    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    console = console or Console(stderr=True)
    bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                   console=console, disable=not progress, transient=False)
    n_done_before = outcome.reused

    def record(k: str, summary: dict | None, error: str | None) -> None:
        first = todo[k][0]
        spec = specs[first]
        out_dir = str(runs_dir / k[:16])
        if summary is not None:
            store.mark_done(k, summary, wall_time_s=summary.get("wall_time_s"),
                            parameters=spec.parameters, config=spec.config,
                            code_version=code_version, stage=spec.stage, out_dir=out_dir)
            outcome.ran += 1
        else:
            store.mark_failed(k, error or "error", parameters=spec.parameters, config=spec.config,
                              code_version=code_version, stage=spec.stage, out_dir=out_dir)
            outcome.failed += 1
        for i in todo[k]:
            outcome.results[i] = summary
            outcome.errors[i] = error
            outcome.timings[i] = summary.get("wall_time_s") if summary else None
            if on_result is not None:
                on_result(i, summary, error)

    with bar:
        task = bar.add_task(description, total=len(specs), completed=n_done_before,
                            info=f"{n_done_before} reused" if n_done_before else "")
        for k in todo:
            spec = specs[todo[k][0]]
            store.mark_running(k, parameters=spec.parameters, config=spec.config,
                               code_version=code_version, stage=spec.stage,
                               out_dir=str(runs_dir / k[:16]))
        submit = _dask_submitter(scheduler, connect_timeout) if scheduler else None
        if submit is None:
            _run_local(todo, specs, runs_dir, workers or _default_workers(), record, bar, task)
        else:
            _run_dask(submit, todo, specs, runs_dir, record, bar, task)
    outcome.wall_time_s = time.perf_counter() - t0
    return outcome


def _short_error(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".strip()


def _advance(bar, task, summary: dict | None, n: int) -> None:
    if summary is not None:
        a = (summary.get("aor") or {}).get("angle_deg")
        hd = summary.get("height_diameter_deg")
        ga = f"{a:.1f}°" if isinstance(a, (int, float)) else "no fit"
        hds = f"{hd:.1f}°" if isinstance(hd, (int, float)) else "n/a"
        info = f"last: Gaussian {ga}, H/D {hds}"
    else:
        info = "last run failed"
    bar.update(task, advance=n, info=info)


def _finish(fut, k: str, n: int, record, bar, task) -> None:
    """Record a finished future: its summary, or its error when the run could not go on
    (recorded as failed; the campaign goes on). Anything else propagates."""
    from demcal.errors import DemcalError

    try:
        summary = fut.result()
    except (DemcalError, FloatingPointError, ValueError, ArithmeticError) as exc:
        record(k, None, _short_error(exc))
        summary = None
    else:
        record(k, summary, None)
    _advance(bar, task, summary, n)


def _run_local(todo, specs, runs_dir, workers, record, bar, task) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    from demcal.errors import SimulationError

    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx,
                               initializer=_worker_init)
    try:
        futures = {pool.submit(run_one, specs[idx[0]].config, str(runs_dir / k[:16])): k
                   for k, idx in todo.items()}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                k = futures[fut]
                try:
                    _finish(fut, k, len(todo[k]), record, bar, task)
                except BrokenProcessPool:
                    raise SimulationError("a worker process died (killed or out of memory); "
                                          "rerun the campaign to resume") from None
    except BaseException:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for p in procs:   # stop the runs in flight now (they are lost, nothing else is)
            p.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _dask_submitter(address: str, timeout: float = 10.0):
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - dask is a dependency
        raise RuntimeError("dask.distributed is not installed") from exc
    from demcal.errors import InputError

    try:
        client = Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address}: {_short_error(exc)}") from None
    return client


def _run_dask(client, todo, specs, runs_dir, record, bar, task) -> None:
    from distributed import as_completed

    try:
        futures = {}
        for k, idx in todo.items():
            fut = client.submit(run_one, specs[idx[0]].config, str(Path(runs_dir).resolve() / k[:16]),
                                key=f"demcal-run-{k}", pure=False)
            futures[fut] = k
        for fut in as_completed(list(futures)):
            k = futures[fut]
            _finish(fut, k, len(todo[k]), record, bar, task)
    finally:
        client.close()
