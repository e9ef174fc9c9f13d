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

from demcal.calibrate.store.runstore import RunStore, run_key, version_for


@dataclass
class RunSpec:
    """One run of a batch: its scene, its resolved config (JSON-ready) and labels."""

    config: dict
    parameters: dict                 # factor values and seed (for tables)
    stage: str = ""
    label: str = ""
    scene: str = "repose"            # demcal.scenes.base registry name


@dataclass
class BatchOutcome:
    """What a batch gave: one entry per spec, in the specs' order."""

    keys: list[str]
    results: list[dict | None]       # the run's summary (None when it failed)
    errors: list[str | None]
    reused: int = 0                  # finished earlier (store hits, salvaged ones included)
    salvaged: int = 0                # finished earlier, store row lost, rebuilt from result.json
    ran: int = 0                     # run now
    failed: int = 0
    wall_time_s: float = 0.0
    timings: list[float | None] = field(default_factory=list)


class StopRequested(KeyboardInterrupt):
    """The campaign stopped because a :class:`StopSwitch` was set: the runs in flight
    finished and were recorded, no new run was started, and the store resumes. A
    ``KeyboardInterrupt`` so that it passes through the strategies as Ctrl-C does."""


@dataclass
class StopSwitch:
    """Asks a campaign to stop at the next run boundary: runs in flight finish and are
    recorded, none is started after it (``demcal calibrate`` sets it on SIGUSR1, the warning
    a batch system such as Slurm sends before its time limit). ``request`` only sets a flag,
    so a signal handler may call it."""

    requested: bool = False
    reason: str = "a stop was requested"

    def request(self, reason: str | None = None) -> None:
        self.requested = True
        if reason:
            self.reason = reason

    def check(self) -> None:
        """Raise :class:`StopRequested` if a stop was asked for."""
        if self.requested:
            raise StopRequested(self.reason)


WATCHDOG_PERIOD_S = 0.5


def _worker_init(parent_pid: int | None = None) -> None:
    """Spawned worker: one numba thread (must happen before numba is imported), and die with
    the campaign process whatever kills it (SIGKILL included): Linux's parent-death signal,
    and a watchdog thread that exits when the parent pid changes (any platform)."""
    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if parent_pid is None:
        return
    import signal
    import threading

    from demcal.scenes.command import set_parent_death_signal

    set_parent_death_signal(signal.SIGKILL)
    if hasattr(signal, "SIGUSR1"):   # the campaign's "stop after the runs in flight", if sent to
        signal.signal(signal.SIGUSR1, signal.SIG_IGN)   # the whole group, must not kill a run
    if os.getppid() != parent_pid:   # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_PERIOD_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="demcal-parent-watchdog", daemon=True).start()


def run_one(scene: str, config: dict, out_dir: str) -> dict:
    """Run one run of ``scene`` (in a worker) and return its JSON-ready summary.

    Also usable on a Dask worker (the repose scene sets its numba thread count per call).
    """
    from demcal.errors import DemcalError, SimulationError
    from demcal.scenes.base import get_scene

    t0 = time.perf_counter()
    try:
        summary = get_scene(scene).run(config, out_dir)
    except (DemcalError, KeyboardInterrupt):
        raise
    except SystemExit as exc:   # a reader that calls sys.exit (meshio on a garbage VTU): this run failed
        raise SimulationError(f"the run's reader gave up (SystemExit: {str(exc.code)[:200]})") from None
    except RecursionError:
        raise SimulationError("the run's output is nested too deeply to read (RecursionError)") from None
    except Exception as exc:   # noqa: BLE001 - anything one run raises is that run's failure
        raise SimulationError(_short_error(exc)[:400]) from None
    if not isinstance(summary, dict):
        raise SimulationError(f"the scene returned {type(summary).__name__}, not a summary")
    summary.setdefault("wall_time_s", time.perf_counter() - t0)
    return summary


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


#: memory of one worker process with the engine loaded (measured: ~370 MB resident)
WORKER_BYTES = 400 * 2**20


def capped_workers(requested: int | None) -> tuple[int, str | None]:
    """The local worker count: ``requested`` (default: one per core), capped by the cores
    this process may use and by the memory :func:`demcal.resources.memory_limit` allows at
    :data:`WORKER_BYTES` a worker; returns it and a note when it was capped."""
    from demcal.resources import format_bytes, memory_limit

    cores = _default_workers()
    by_memory = max(1, int(memory_limit() // WORKER_BYTES))
    n = min(requested or cores, cores, by_memory)
    if requested is None or n >= requested:
        return n, None
    why = (f"{cores} cores" if n == cores else
           f"{format_bytes(memory_limit())} of memory at {format_bytes(WORKER_BYTES)} a worker")
    return n, f"workers = {requested} capped at {n} ({why})"


def run_batch(specs: Sequence[RunSpec], store: RunStore, runs_dir: str | Path, *,
              code_version: "str | Callable[[str | None, dict], str]",
              workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, description: str = "DEM runs",
              console=None, connect_timeout: float = 10.0,
              on_result: Callable[[int, dict | None, str | None], None] | None = None,
              executor: "Executor | None" = None,
              on_warning: Callable[[str], None] | None = None) -> BatchOutcome:
    """Run every spec not already done in ``store``; return all results in spec order.

    ``runs_dir/<key[:16]>/`` holds each run's files. ``workers`` defaults to the number of
    cores (local) and is ignored with a ``scheduler`` address (the cluster decides; give it
    one thread per worker, ``dask worker ADDRESS --nthreads 1``, for one run per core).
    ``executor`` (from :func:`open_executor`) reuses one pool or cluster connection over
    several batches; without one, the batch opens and closes its own.
    Identical specs in one batch run once. A run whose row was lost but whose folder holds
    its ``result.json`` is recovered, not run (:mod:`demcal.calibrate.store.salvage`); ``on_warning``
    hears a line saying so before any run starts. ``code_version`` is one version for every
    run, or a callable ``(scene, config) → version`` (a campaign's
    :class:`~demcal.calibrate.store.versions.CodeVersions`: each scene's own).
    """
    runs_dir = Path(runs_dir)
    versions = [version_for(code_version, s.scene, s.config) for s in specs]
    keys = [run_key(s.config, v, scene=s.scene) for s, v in zip(specs, versions)]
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
        elif k not in todo and (summary := _salvage(specs[i], store, runs_dir, k, versions[i])):
            outcome.results[i] = summary
            outcome.timings[i] = summary.get("wall_time_s")
            outcome.reused += 1
            outcome.salvaged += 1
        else:
            todo.setdefault(k, []).append(i)
    if outcome.salvaged and on_warning is not None:
        on_warning(f"{description}: {outcome.salvaged} finished run(s) had lost their row in "
                   f"{store.path} (the machine stopped before the store reached its file); "
                   "recovered from their result.json, not run again")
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
            _mark_done(store, k, spec, summary, versions[first], out_dir)
            outcome.ran += 1
        else:
            store.mark_failed(k, error or "error", parameters=spec.parameters, config=spec.config,
                              code_version=versions[first], stage=spec.stage, out_dir=out_dir)
            outcome.failed += 1
        for i in todo[k]:
            outcome.results[i] = summary
            outcome.errors[i] = error
            outcome.timings[i] = summary.get("wall_time_s") if summary else None
            if on_result is not None:
                on_result(i, summary, error)

    stop = getattr(executor, "stop", None)
    if stop is not None:
        stop.check()   # asked to stop between batches: start nothing
    with bar:
        task = bar.add_task(description, total=len(specs), completed=n_done_before,
                            info=f"{n_done_before} reused" if n_done_before else "")
        for k in todo:
            spec = specs[todo[k][0]]
            store.mark_running(k, parameters=spec.parameters, config=spec.config,
                               code_version=versions[todo[k][0]], stage=spec.stage,
                               out_dir=str(runs_dir / k[:16]))
        if executor is not None:
            executor.run(todo, specs, runs_dir, record, bar, task)
        else:
            with open_executor(workers=workers, scheduler=scheduler,
                               connect_timeout=connect_timeout) as ex:
                ex.run(todo, specs, runs_dir, record, bar, task)
    outcome.wall_time_s = time.perf_counter() - t0
    return outcome


def _salvage(spec: RunSpec, store: RunStore, runs_dir: Path, key: str,
             code_version: str) -> dict | None:
    """A finished run whose store row was lost (a machine switched off before the store's
    last transactions reached the file): its summary rebuilt from ``result.json``
    (:mod:`demcal.calibrate.store.salvage`) and recorded as done, or ``None``."""
    from demcal.calibrate.store.salvage import salvage_summary

    run_dir = runs_dir / key[:16]
    summary = salvage_summary(spec.scene, spec.config, run_dir)
    if summary is not None:
        _mark_done(store, key, spec, summary, code_version, str(run_dir))
    return summary


def _mark_done(store: RunStore, key: str, spec: RunSpec, summary: dict, code_version: str,
               out_dir: str) -> None:
    store.mark_done(key, summary, wall_time_s=summary.get("wall_time_s"), parameters=spec.parameters,
                    config=spec.config, code_version=code_version, stage=spec.stage, out_dir=out_dir)


def _short_error(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".strip()


def _advance(bar, task, summary: dict | None, n: int) -> None:
    if summary is not None:
        shown = []
        for name, v in list((summary.get("responses") or {}).items())[:3]:
            # degrees only where the response is an angle (cohesive_index is in mm)
            unit = "°" if name.endswith("_deg") else ""
            shown.append(f"{name} {v:.1f}{unit}" if isinstance(v, (int, float)) else f"{name} n/a")
        info = "last: " + (", ".join(shown) or "done")
    else:
        info = "last run failed"
    bar.update(task, advance=n, info=info)


def _finish(fut, k: str, n: int, record, bar, task) -> None:
    """Record a finished future: its summary, or its error when the run could not go on
    (recorded as failed; the campaign goes on). Anything else propagates."""
    from demcal.errors import DemcalError

    from concurrent.futures.process import BrokenProcessPool

    try:
        summary = fut.result()
    except BrokenProcessPool:
        raise
    except (DemcalError, FloatingPointError, ValueError, ArithmeticError, SystemExit, RecursionError,
            TypeError, KeyError, AttributeError, OSError) as exc:
        record(k, None, _short_error(exc))
        summary = None
    else:
        record(k, summary, None)
    _advance(bar, task, summary, n)


class Executor:
    """Where the runs go: local worker processes or a Dask cluster (:func:`open_executor`)."""

    def run(self, todo, specs, runs_dir, record, bar, task) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalExecutor(Executor):
    """A spawn-context process pool, started on first use and kept for later batches.

    Its workers die with this process (:func:`_worker_init`); Ctrl-C or any error stops the
    runs in flight (they are lost, nothing else is) and the pool with them. At most
    ``workers`` runs are submitted at a time, so that a ``stop`` switch set during a batch
    lets the runs in flight finish and starts no other (:class:`StopRequested` then).
    """

    def __init__(self, workers: int | None = None, stop: StopSwitch | None = None):
        self.workers, self.note = capped_workers(workers)
        self.stop = stop
        self._pool = None

    def _ensure(self):
        if self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"),
                                             initializer=_worker_init, initargs=(os.getpid(),))
        return self._pool

    def run(self, todo, specs, runs_dir, record, bar, task) -> None:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        from demcal.errors import SimulationError

        pool = self._ensure()
        queue = list(todo)
        futures: dict = {}
        pending: set = set()
        try:
            while True:
                while queue and len(pending) < self.workers and not (self.stop and self.stop.requested):
                    k = queue.pop(0)
                    spec = specs[todo[k][0]]
                    fut = pool.submit(run_one, spec.scene, spec.config, str(runs_dir / k[:16]))
                    futures[fut] = k
                    pending.add(fut)
                if not pending:
                    break
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    k = futures.pop(fut)
                    try:
                        _finish(fut, k, len(todo[k]), record, bar, task)
                    except BrokenProcessPool:
                        raise SimulationError("a worker process died (killed or out of memory); "
                                              "rerun the campaign to resume") from None
        except BaseException:
            self._terminate()
            raise
        if queue and self.stop is not None:
            self.stop.check()   # the runs in flight are recorded; the rest wait for the resume

    def _terminate(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        for p in list((getattr(pool, "_processes", None) or {}).values()):
            p.terminate()   # the runs in flight now
        pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True)


class DaskExecutor(Executor):
    """Runs submitted to a Dask scheduler; results come back to this process."""

    def __init__(self, client, stop: StopSwitch | None = None):
        self.client = client
        self.stop = stop   # checked between batches: a batch submitted to the cluster finishes

    def run(self, todo, specs, runs_dir, record, bar, task) -> None:
        from distributed import as_completed

        futures = {}
        for k, idx in todo.items():
            fut = self.client.submit(run_one, specs[idx[0]].scene, specs[idx[0]].config,
                                     str(Path(runs_dir).resolve() / k[:16]),
                                     key=f"demcal-run-{k}", pure=False)
            futures[fut] = k
        for fut in as_completed(list(futures)):
            k = futures[fut]
            _finish(fut, k, len(todo[k]), record, bar, task)

    def close(self) -> None:
        self.client.close()


def open_executor(*, workers: int | None = None, scheduler: str | None = None,
                  connect_timeout: float = 10.0, stop: StopSwitch | None = None) -> Executor:
    """Local processes, or (``scheduler`` given) a connection to that Dask scheduler.

    An address that does not answer, or answers but is not a Dask scheduler, is an
    :class:`~demcal.errors.InputError` within ``connect_timeout``. ``stop``: a
    :class:`StopSwitch` the executor obeys at run boundaries (locally) or between batches
    (Dask: what was submitted to the cluster finishes).
    """
    if scheduler:
        return DaskExecutor(_dask_client(scheduler, connect_timeout), stop=stop)
    return LocalExecutor(workers, stop=stop)


def probe_dask_scheduler(address: str, timeout: float = 10.0) -> None:
    """Check that ``address`` is a Dask scheduler before Dask's client reads from it.

    A Dask server sends its handshake first: an 8-byte frame length, then a small msgpack
    message naming ``pickle-protocol``. Anything else (silence, an HTTP banner, an SSH
    greeting) would make the client allocate a "frame" of whatever length the first bytes
    spell, so it is refused here, within ``timeout`` seconds. Only ``tcp://`` (or bare
    ``host:port``) addresses are probed.
    """
    import socket
    import struct

    from demcal.errors import InputError

    where = address.split("://", 1)[1] if "://" in address else address
    if "://" in address and not address.startswith("tcp://"):
        scheme = address.split("://", 1)[0]
        raise InputError(f"--scheduler {address}: the {scheme}:// scheme is not supported here "
                         "(give tcp://HOST:PORT)")
    host, sep, port = where.rpartition(":")
    if not sep or not port.isdigit():
        raise InputError(f"--scheduler {address}: expected tcp://HOST:PORT")
    host = host.strip("[]") or "127.0.0.1"
    deadline = time.monotonic() + timeout
    try:
        with socket.create_connection((host, int(port)), timeout=timeout) as sock:
            def read(n: int) -> bytes:
                buf = b""
                while len(buf) < n:
                    sock.settimeout(max(deadline - time.monotonic(), 0.01))
                    chunk = sock.recv(n - len(buf))
                    if not chunk:
                        break
                    buf += chunk
                return buf

            head = read(8)
            size = struct.unpack("<Q", head)[0] if len(head) == 8 else None
            body = read(size) if size is not None and 0 < size < (1 << 20) else b""
    except socket.timeout:
        raise InputError(f"--scheduler {address}: not a Dask scheduler (no handshake within "
                         f"{timeout:g} s)") from None
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address}: "
                         f"{exc.strerror or type(exc).__name__}") from None
    if b"pickle-protocol" not in body:
        raise InputError(f"--scheduler {address}: not a Dask scheduler (it answered with "
                         f"something else: {head[:8]!r})")


def _dask_client(address: str, timeout: float = 10.0):
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - dask is a dependency
        raise RuntimeError("dask.distributed is not installed") from exc
    from demcal.errors import InputError

    probe_dask_scheduler(address, timeout)
    try:
        return Client(address, timeout=f"{timeout}s")
    except Exception as exc:   # noqa: BLE001 - a fake handshake, a protocol error: one line
        raise InputError(f"cannot reach the Dask scheduler at {address}: {_short_error(exc)}") from None
