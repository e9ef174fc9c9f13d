"""The one JSON writer of demcal: strict JSON, written atomically.

Every JSON output (``result.json``, saved fits and models, ``--json`` on stdout, the run
store's canonical keys) goes through :func:`to_jsonable`, so that they all agree on what a
value becomes: numpy scalars and arrays become Python numbers and lists, tuples become
lists, paths become strings, and NaN and ±inf — which strict JSON (RFC 8259) has no
literal for — become ``null``. :func:`write_json` writes a temporary file in the target's
folder and renames it over the target (``os.replace``, atomic on POSIX), so a reader or a
crash never sees half a file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path, PurePath
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "dumps", "write_json", "write_text_atomic", "temp_beside"]


def to_jsonable(obj: Any) -> Any:
    """A copy of ``obj`` made of plain JSON values (dict with str keys, list, str, int, float,
    bool, None); non-finite floats become None. Raises TypeError for anything else."""
    if obj is None or isinstance(obj, (str, bool)):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):   # numpy scalars: bool_, integer, floating
        return to_jsonable(obj.item())
    if isinstance(obj, PurePath):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def dumps(obj: Any, *, indent: int | None = 2, sort_keys: bool = False,
          compact: bool = False) -> str:
    """``obj`` as strict JSON text (see :func:`to_jsonable`); ``compact`` drops all spaces
    (with ``sort_keys``, a canonical form for hashing)."""
    kwargs: dict = {"separators": (",", ":"), "indent": None} if compact else {"indent": indent}
    return json.dumps(to_jsonable(obj), allow_nan=False, sort_keys=sort_keys, **kwargs)


def temp_beside(path: str | Path) -> Path:
    """A new empty temporary file next to ``path`` (same file system, so ``os.replace``
    onto ``path`` is atomic); the folder is created if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    return Path(tmp)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    path = Path(path)
    tmp = temp_beside(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_json(path: str | Path, obj: Any, *, indent: int | None = 2) -> Path:
    """Write ``obj`` as strict JSON (NaN/inf → null, numpy → Python) to ``path``, atomically."""
    return write_text_atomic(path, dumps(obj, indent=indent) + "\n")
