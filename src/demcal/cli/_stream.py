"""What the CLI does to its streams and signals before a verb runs.

- :func:`install_ascii_fallback`: in an ASCII locale (``LANG=C``, a minimal container,
  ``PYTHONIOENCODING`` unset) stdout and stderr cannot encode "°" or "²". Rather than a
  ``UnicodeEncodeError`` after the work is done, such a stream writes an ASCII spelling of
  the characters demcal prints ("°" → " deg", "²" → "^2", "±" → "+/-", ...) and "?" for
  anything else. A UTF-8 stream is left as it is.
- :func:`sigterm_as_exit`: while a verb that writes big outputs runs, SIGTERM raises
  ``SystemExit(143)`` in the main thread, so that ``finally`` blocks remove temporary
  files as they do for Ctrl-C (the default action would end the process at once).
- :func:`warnings_as_lines`: within the block, a Python warning (the engine's advice, a
  preset the config file shadows) is one ``warning: ...`` line on stderr, not a file and
  line number with the source.
"""

from __future__ import annotations

import codecs
import contextlib
import signal
import sys
import threading
from typing import Iterator

#: ASCII spellings of the non-ASCII characters demcal's output uses.
ASCII_SPELLINGS = {
    "°": " deg", "²": "^2", "³": "^3", "±": "+/-", "—": "-", "–": "-", "→": "->",
    "←": "<-", "×": "x", "≥": ">=", "≤": "<=", "≈": "~", "≳": ">~", "≲": "<~", "·": "*",
    "γ": "gamma", "μ": "mu", "δ": "delta", "θ": "theta", "α": "alpha", "β": "beta",
    "ν": "nu", "ρ": "rho", "ω": "omega", "…": "...", "√": "sqrt", "’": "'", "‘": "'",
    "“": '"', "”": '"', "•": "*", "━": "-", "─": "-", "│": "|", "…": "...",
}
HANDLER = "demcal-ascii"


def _ascii_handler(err: UnicodeError) -> tuple[str, int]:
    if not isinstance(err, UnicodeEncodeError):
        raise err
    bad = err.object[err.start:err.end]
    return "".join(ASCII_SPELLINGS.get(ch, "?") for ch in bad), err.end


codecs.register_error(HANDLER, _ascii_handler)


def can_encode(stream, text: str = "°²") -> bool:
    """Whether ``stream``'s encoding can write ``text``."""
    enc = getattr(stream, "encoding", None) or "ascii"
    try:
        text.encode(enc)
    except (UnicodeEncodeError, LookupError):
        return False
    return True


def install_ascii_fallback() -> None:
    """Let stdout and stderr that cannot encode "°"/"²" write ASCII spellings instead."""
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name, None)
        if stream is None or can_encode(stream):
            continue
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is None:
            continue
        try:
            reconfigure(errors=HANDLER)
        except (ValueError, OSError):   # pragma: no cover - a stream that cannot change
            pass


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    import typer

    typer.echo(f"warning: {message}", err=True)


@contextlib.contextmanager
def warnings_as_lines() -> Iterator[None]:
    """Within the block, each warning shown is one ``warning: MESSAGE`` line on stderr."""
    import warnings

    with warnings.catch_warnings():
        warnings.showwarning = _one_line_warning
        yield


@contextlib.contextmanager
def sigterm_as_exit() -> Iterator[None]:
    """Within the block, SIGTERM raises ``SystemExit(143)`` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum, frame):   # noqa: ARG001
        raise SystemExit(128 + signum)

    try:
        old = signal.signal(signal.SIGTERM, _raise)
    except (ValueError, OSError):   # pragma: no cover
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
