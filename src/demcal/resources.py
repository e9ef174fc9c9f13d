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


def check_count(n: float, limit: float, what: str, *, force: bool = False, hint: str = "") -> None:
    """Refuse a count ``n`` (frames, steps, runs…) above a sane ``limit``."""
    if force or n <= limit:
        return
    tail = f"; {hint}" if hint else ""
    raise InputError(f"{what}: {n:.3g} is more than the limit {limit:.3g}{tail}")
