"""Resource guards: estimate what a request needs before allocating, refuse what cannot fit.

A careless value (``particles.count = 1e9``, ``--replicates 1e8``, ``--starts 1e8``) must be
an immediate one-line :class:`~demcal.errors.InputError` that names the estimate and the
limit, not a process that grows until the machine swaps. The limits are the machine's:
half of the memory available now (``MemAvailable`` of ``/proc/meminfo``, else
``os.sysconf``), the free space of the output's file system, and a time budget for
searches. ``force=True`` (the CLI's ``--force``) skips a refusal where trying is sensible.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from demcal.errors import InputError

#: Fraction of the available memory one request may take.
MEMORY_FRACTION = 0.5
#: Fraction of the free disk space one output may take.
DISK_FRACTION = 0.5
#: Engine memory per particle, bytes: state, forces, cell and neighbour lists with contact
#: history. Measured 0.6-0.8 kB (max RSS over the numba baseline, touching cubic lattices of
#: 1.25e5 and 3.4e5 spheres, 6 neighbours each); a loose heap has up to twice the neighbours.
ENGINE_BYTES_PER_PARTICLE = 2000
#: Bytes one particle adds to one output frame: trajectory.npz (x, v, ω: 9 float64) and
#: a VTU file (points, radius, velocity, angular velocity, id, vertex cell).
FRAME_BYTES_PER_PARTICLE = 72 + 120
#: Most time steps / output frames a run may ask for without ``--force``.
MAX_STEPS = 1e9
MAX_FRAMES = 1e5


def format_bytes(n: float) -> str:
    """``n`` bytes as ``"1.5 GB"`` (decimal units)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"  # pragma: no cover


def format_seconds(s: float) -> str:
    """``s`` seconds as ``"42 s"``, ``"3.1 h"``, ``"12 days"``."""
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    if s < 172800:
        return f"{s / 3600:.3g} h"
    return f"{s / 86400:.3g} days"


def available_memory() -> int:
    """Memory available to a new allocation, bytes (``MemAvailable``; else free pages)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # not POSIX: no guard rather than a wrong one
        return 1 << 62


def memory_limit() -> int:
    """The most one request may allocate, bytes (:data:`MEMORY_FRACTION` of the available)."""
    return int(MEMORY_FRACTION * available_memory())


def check_memory(estimate: float, what: str, *, force: bool = False, hint: str = "") -> None:
    """Refuse ``what`` when its ``estimate`` (bytes) exceeds :func:`memory_limit`.

    The message names the estimate, the limit and (``hint``) what to change; with
    ``force`` the check is skipped.
    """
    if force:
        return
    limit = memory_limit()
    if estimate > limit:
        tail = f"; {hint}" if hint else ""
        raise InputError(
            f"{what} needs about {format_bytes(estimate)} of memory, more than the limit "
            f"{format_bytes(limit)} (half of the {format_bytes(available_memory())} available)"
            f"{tail}")


def check_disk(estimate: float, where: str | Path, what: str, *, force: bool = False,
               hint: str = "") -> None:
    """Refuse ``what`` when its output ``estimate`` (bytes) exceeds half the free space at
    ``where`` (its nearest existing folder)."""
    if force:
        return
    p = Path(where).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        free = shutil.disk_usage(p).free
    except OSError:
        return
    limit = DISK_FRACTION * free
    if estimate > limit:
        tail = f"; {hint}" if hint else ""
        raise InputError(
            f"{what} would write about {format_bytes(estimate)}, more than the limit "
            f"{format_bytes(limit)} (half of the {format_bytes(free)} free at {p}){tail}")


def check_particles(n: int, what: str, *, force: bool = False) -> None:
    """Refuse ``n`` particles when the engine's estimated memory exceeds the limit."""
    check_memory(float(n) * ENGINE_BYTES_PER_PARTICLE, f"{what} ({n:.3g} particles)",
                 force=force, hint="use fewer particles (or --force)")


def check_run_length(t_end: float, dt: float, output_every: float | None, where: str, *,
                     force: bool | None = False) -> tuple[float, float]:
    """Check a run's step and frame counts; returns ``(n_steps, n_frames)``.

    ``output_every`` below ``dt`` (a frame every step, thousands of files) is an error even
    with ``force``; more than :data:`MAX_STEPS` steps or :data:`MAX_FRAMES` frames is
    refused unless ``force``; ``force=None`` means the caller has no ``--force`` to offer.
    ``where`` prefixes the messages (file and key).
    """
    more = "" if force is None else " (or --force)"
    n_steps = t_end / dt
    check_count(n_steps, MAX_STEPS, f"{where}: t_end / dt = {t_end:g} s / {dt:.3g} s steps",
                force=bool(force), hint=f"use a larger dt or a shorter t_end{more}")
    if output_every is None:
        return n_steps, 0.0
    if output_every < dt:
        raise InputError(f"{where}: output_every = {output_every:.3g} s is below the time step "
                         f"{dt:.3g} s (a frame every step); give output_every >= dt")
    n_frames = t_end / output_every + 1
    check_count(n_frames, MAX_FRAMES, f"{where}: output frames (t_end / output_every)",
                force=bool(force), hint=f"use a larger output_every{more}")
    return n_steps, n_frames


def check_count(n: float, limit: float, what: str, *, force: bool = False, hint: str = "") -> None:
    """Refuse a count ``n`` (frames, steps, runs…) above a sane ``limit``."""
    if force or n <= limit:
        return
    tail = f"; {hint}" if hint else ""
    raise InputError(f"{what}: {n:.3g}, more than the limit {limit:.3g}{tail}")
