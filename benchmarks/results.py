"""Shared by the benchmark scripts: update one script's section of ``RESULTS.md``.

Each script owns the section headed ``## <script name>``; rerunning a script replaces its
section and leaves the others as they are.
"""

from __future__ import annotations

import re
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"


def update_section(section: str, block: str, path: Path = RESULTS) -> None:
    """Replace the ``## section`` block of ``path`` with ``block`` (append it if absent)."""
    heading = f"## {section}"
    block = block.strip("\n")
    if not block.startswith(heading):
        block = f"{heading}\n\n{block}"
    block += "\n"
    old = path.read_text() if path.exists() else "# Benchmark results\n"
    pattern = re.compile(rf"^{re.escape(heading)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(old):
        new = pattern.sub(lambda _: block + "\n", old)
    else:
        new = old.rstrip("\n") + "\n\n" + block
    path.write_text(new)
