"""In-process CLI calls that map exceptions the way ``demcal.cli.main`` does (issue 13 tests)."""

from __future__ import annotations

import time

from typer.testing import CliRunner

from demcal.cli import app
from demcal.errors import InputError

runner = CliRunner()


def invoke(*args) -> tuple[int, str]:
    """Exit code and output of ``demcal ARGS``; an unexpected exception propagates (a bug)."""
    res = runner.invoke(app, [str(a) for a in args], catch_exceptions=True)
    exc = res.exception
    if isinstance(exc, InputError):
        return 2, f"error: {exc}"
    if isinstance(exc, (FileNotFoundError, IsADirectoryError, PermissionError)):
        return 2, f"error: {exc.strerror or exc}: {exc.filename}"
    if exc is not None and not isinstance(exc, SystemExit):
        raise exc
    return res.exit_code, res.output


def user_error(*args, within: float = 30.0) -> str:
    """``demcal ARGS`` must be a one-line ``error:`` with exit 2 within ``within`` s."""
    t0 = time.perf_counter()
    code, out = invoke(*args)
    assert time.perf_counter() - t0 < within
    assert code == 2, out
    assert out.startswith("error: ") and "\n" not in out.strip(), out
    return out
