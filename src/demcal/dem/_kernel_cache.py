"""Keep numba's on-disk kernel cache consistent with the engine's sources.

numba's ``cache=True`` checks only the file that *defines* a kernel: a force loop compiled
with an older ``contact.py`` or ``walls.py`` inlined into it would be loaded from the cache
unchanged after those files changed — silently running old physics. Before any kernel is
imported, this compares a hash of all engine sources with the one recorded next to the
cache and, when they differ, removes the engine's cache files so they are rebuilt.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent
#: Sources whose code ends up inside cached kernels of this package.
_SOURCES = ("contact.py", "forces.py", "integrate.py", "neighbors.py", "pair_blocks.py", "walls.py",
            "slots.py", "sleep.py")
_STAMP = "demcal_kernels.sha256"


def sources_hash() -> str:
    """SHA-256 over the engine's kernel sources (the contact sub-models' included)."""
    h = hashlib.sha256()
    names = list(_SOURCES) + sorted(str(p.relative_to(_HERE))
                                    for p in (_HERE / "submodels").glob("*.py"))
    for name in names:
        p = _HERE / name
        h.update(name.encode())
        h.update(p.read_bytes() if p.is_file() else b"")
    return h.hexdigest()


def invalidate_stale_cache() -> bool:
    """Remove cached engine kernels built from other sources; True if any were removed."""
    cache = _HERE / "__pycache__"
    stamp = cache / _STAMP
    current = sources_hash()
    try:
        if stamp.read_text().strip() == current:
            return False
    except OSError:
        pass
    removed = False
    if cache.is_dir():
        stems = tuple(n[:-3] + "." for n in _SOURCES)
        for f in cache.iterdir():
            if f.name.startswith(stems) and f.suffix in (".nbi", ".nbc"):
                try:
                    f.unlink()
                    removed = True
                except OSError:       # another process removed it first, or read-only
                    pass
    try:
        cache.mkdir(exist_ok=True)
        tmp = cache / f".{_STAMP}.{os.getpid()}"
        tmp.write_text(current + "\n")
        os.replace(tmp, stamp)
    except OSError:                   # read-only install: numba caches elsewhere anyway
        pass
    return removed
