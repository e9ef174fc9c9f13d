"""Path safety for the web app: a request names a file *under* the served folder, or nothing.

Every file the app sends goes through :func:`safe_file`. A relative path with ``..``, an
absolute path, a NUL byte, or one whose real location (symlinks resolved) lies outside the
root is refused the same way a missing file is: :class:`NotUnderRoot` (the app answers 404),
so a probe learns nothing about what exists outside.
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath

__all__ = ["NotUnderRoot", "is_under", "safe_file", "SERVED_SUFFIXES"]

#: The only file types the app serves (figures, the report, tables, a run's text output).
SERVED_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".svg", ".html", ".csv", ".json", ".txt",
                             ".toml", ".log"})


class NotUnderRoot(LookupError):
    """The path is not a servable file under the root (missing, outside, or not allowed)."""


def is_under(path: Path, root: Path) -> bool:
    """True if ``path`` (resolved, symlinks followed) lies in the resolved ``root``."""
    try:
        path.resolve(strict=True).relative_to(root.resolve(strict=True))
    except (OSError, ValueError, RuntimeError):   # missing, outside, or a symlink loop
        return False
    return True


def safe_file(root: Path, rel: str, *, suffixes: frozenset[str] = SERVED_SUFFIXES) -> Path:
    """The real path of the file ``rel`` (a ``/``-separated path) under ``root``.

    Raises :class:`NotUnderRoot` for an empty, absolute or ``..`` path, a NUL byte, a
    path whose resolved target is outside ``root``, a non-file, or a suffix not in
    ``suffixes``.
    """
    if not rel or "\x00" in rel or "\\" in rel:
        raise NotUnderRoot(rel)
    pure = PurePosixPath(rel)
    if pure.is_absolute() or any(part in ("..", "") for part in rel.split("/")):
        raise NotUnderRoot(rel)
    if pure.suffix.lower() not in suffixes:
        raise NotUnderRoot(rel)
    try:
        real = (root / pure).resolve(strict=True)
        real.relative_to(root.resolve(strict=True))
    except (OSError, ValueError, RuntimeError):
        raise NotUnderRoot(rel) from None
    if not real.is_file():
        raise NotUnderRoot(rel)
    return real
