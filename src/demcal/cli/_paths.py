"""Checks of the output paths the verbs are given (``--out``, ``--save``, ``--plot``…).

A path that cannot be written is a one-line :class:`~demcal.errors.InputError` before any
work starts, not a traceback after it: an output folder that is an existing file, an
output file that is an existing folder, or a path with a file among its parents.
"""

from __future__ import annotations

from pathlib import Path

from demcal.errors import InputError


def _check_parents(p: Path, option: str) -> None:
    for parent in p.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{option} {p}: {parent} is a file, not a folder")
            return


def out_dir(path: Path | str | None, option: str = "--out") -> Path | None:
    """``path`` as an output folder: missing (it will be created) or an existing folder."""
    if path is None:
        return None
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{option} {p}: is an existing file, not a folder")
    _check_parents(p, option)
    return p


def out_file(path: Path | str | None, option: str = "--out") -> Path | None:
    """``path`` as an output file: missing or an existing file (replaced), not a folder."""
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{option} {p}: is a folder, give a file name")
    _check_parents(p, option)
    return p
