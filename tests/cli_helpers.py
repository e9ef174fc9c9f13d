"""In-process runs of the ``demcal`` console entry point, shared by the CLI tests."""

from __future__ import annotations

import sys

from demcal.cli import main


def run(args, capsys, monkeypatch):
    """Run the console entry point in-process; returns (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["demcal", *map(str, args)])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    out = capsys.readouterr()
    return code, out.out, out.err
