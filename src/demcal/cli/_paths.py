"""Checks of the output paths the verbs are given (``--out``, ``--save``, ``--plot``…).

A path that cannot be written is a one-line :class:`~demcal.errors.InputError` before any
work starts, not a traceback after it. :func:`out_dir` and :func:`out_file` refuse

- an output folder that is an existing file, an output file that is an existing folder,
  a device, a FIFO or a socket, and a path with a file among its parents;
- a name that the file system cannot hold (a component longer than ``NAME_MAX``, 255
  bytes on Linux, a whole path longer than ``PATH_MAX``, a NUL byte);
- a place that cannot be written: the nearest existing folder is on a read-only file
  system, is not writable by this user, or refuses a probe file (created and removed at
  once, so a refused request leaves nothing behind);
- a file system with less than :data:`MIN_FREE_BYTES` free.

Nothing is created by the checks: a missing output folder is made by the verb once its
input has been accepted. Errors that still happen while writing (the disk fills during a
run) are turned into one line by :func:`demcal.cli.main`, see :func:`describe_os_error`.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path

from demcal.errors import InputError

#: Least free space an output place must have before a verb starts (bytes): a result.json,
#: a model or a figure is a few kB to a few MB; below 1 MB the first write would fail.
MIN_FREE_BYTES = 1_000_000
#: Longest whole path Linux accepts (``PATH_MAX``, bytes with the final NUL).
PATH_MAX = 4096


def _exists(p: Path) -> bool:
    try:
        os.stat(p)
    except (OSError, ValueError):   # missing, a name too long, a NUL byte...
        return False
    return True


def _nearest_existing(p: Path) -> Path:
    a = p.absolute()
    while not _exists(a) and a != a.parent:
        a = a.parent
    return a


def _check_parents(p: Path, option: str) -> None:
    for parent in p.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{option} {p}: {parent} is a file, not a folder")
            return


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def check_name(p: Path, option: str) -> None:
    """Refuse a path the file system cannot hold: NUL bytes, over-long names or path."""
    text = str(p)
    if "\0" in text:
        raise InputError(f"{option}: the path contains a NUL byte")
    whole = os.fsencode(str(p.absolute()))
    if len(whole) >= PATH_MAX:
        raise InputError(f"{option} {text[:60]}...: the path is {len(whole)} bytes long, "
                         f"more than the limit {PATH_MAX - 1} (PATH_MAX)")
    limit = _name_max(_nearest_existing(p))
    for part in p.parts:
        n = len(os.fsencode(part))
        if n > limit:
            raise InputError(f"{option} {text[:60]}...: the name {part[:30]}... is {n} bytes "
                             f"long, more than the file system allows ({limit})")


def check_writable_place(p: Path, option: str, *, min_free: int = MIN_FREE_BYTES) -> None:
    """Refuse ``p`` (a file or folder to write, existing or not) when its nearest existing
    folder is read-only, not writable, refuses a probe file or has under ``min_free``
    bytes free. Leaves nothing behind."""
    folder = _nearest_existing(p)
    if not folder.is_dir():
        folder = folder.parent
    try:
        st = os.statvfs(folder)
    except OSError:
        st = None
    if st is not None and st.f_flag & os.ST_RDONLY:
        raise InputError(f"{option} {p}: {folder} is on a read-only file system")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {p}: {folder} is not writable (permission denied)")
    try:   # the only test that the kernel will really accept a new file there
        fd, probe = tempfile.mkstemp(prefix=".demcal-probe.", dir=folder)
    except OSError as exc:
        raise InputError(f"{option} {p}: cannot write in {folder} "
                         f"({exc.strerror or exc})") from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass
    if st is not None:
        free = st.f_bavail * st.f_frsize
        if free < min_free:
            raise InputError(f"{option} {p}: no space left at {folder} ({free} bytes free, "
                             f"at least {min_free} needed)")
    if p.exists() and not p.is_dir() and not os.access(p, os.W_OK):
        raise InputError(f"{option} {p}: the existing file is not writable (permission denied)")


def _special(p: Path) -> str | None:
    try:
        mode = p.stat().st_mode
    except OSError:
        return None
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):
        if test(mode):
            return name
    return None


def out_dir(path: Path | str | None, option: str = "--out") -> Path | None:
    """``path`` as an output folder: missing (it will be created) or an existing folder,
    in a place that can be written (see the module docstring)."""
    if path is None:
        return None
    p = Path(path)
    check_name(p, option)
    if p.exists() and not p.is_dir():
        what = _special(p) or "an existing file"
        raise InputError(f"{option} {p}: is {what}, not a folder")
    _check_parents(p, option)
    check_writable_place(p, option)
    return p


def out_file(path: Path | str | None, option: str = "--out") -> Path | None:
    """``path`` as an output file: missing or an existing regular file (replaced), not a
    folder, device, FIFO or socket, in a place that can be written."""
    if path is None:
        return None
    p = Path(path)
    check_name(p, option)
    if p.is_dir():
        raise InputError(f"{option} {p}: is a folder, give a file name")
    special = _special(p)
    if special:
        raise InputError(f"{option} {p}: is {special}, not a regular file")
    _check_parents(p, option)
    check_writable_place(p, option)
    return p


def describe_os_error(exc: OSError) -> str:
    """One line for an ``OSError`` met while reading or writing: the path and the cause."""
    cause = exc.strerror or (errno.errorcode.get(exc.errno or 0) if exc.errno else None) or str(exc)
    where = exc.filename if exc.filename is not None else None
    if where is None:
        return f"{cause}"
    extra = f" -> {exc.filename2}" if getattr(exc, "filename2", None) else ""
    return f"{cause}: {where}{extra}"
