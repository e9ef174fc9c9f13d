"""Check that every distribution installed in this interpreter has the lock file's version.

Exit 0 when all agree, 1 with one line per disagreement otherwise (a package missing from
the lock counts: it was installed from outside the lock). `make install` runs it after
installing, and tests/test_lock.py runs it on the test environment.
"""

from __future__ import annotations

import sys
from importlib import metadata
from pathlib import Path


def canonical(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def read_lock(path: str | Path) -> dict[str, str]:
    pins = {}
    for raw in Path(path).read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        if not sep:
            raise ValueError(f"{path}: not name==version: {raw!r}")
        pins[canonical(name.split("[")[0].strip())] = version.strip()
    return pins


def mismatches(lock: dict[str, str], skip: str = "demcal") -> list[str]:
    out = []
    for d in metadata.distributions():
        name = d.metadata["Name"]
        if not name or canonical(name) == skip:
            continue
        want = lock.get(canonical(name))
        if want is None:
            out.append(f"{name} {d.version}: not in the lock")
        elif want != d.version:
            out.append(f"{name} {d.version}: the lock says {want}")
    return sorted(set(out))


def main(path: str) -> int:
    bad = mismatches(read_lock(path))
    for line in bad:
        print(f"lock: {line}", file=sys.stderr)
    if bad:
        print(f"lock: {len(bad)} package(s) differ from {path} (`make lock` refreshes it on purpose)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "requirements.lock"))
