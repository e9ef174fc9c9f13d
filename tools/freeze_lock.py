"""Write the lock file: every distribution installed in this interpreter, name==version.

Used by `make lock` in a throw-away venv where `.[test,lammps]` was just resolved afresh.
The project itself (installed editable) is left out; pip, setuptools and wheel are kept,
since `make install` installs them too.
"""

from __future__ import annotations

import sys
from importlib import metadata
from pathlib import Path

from check_lock import canonical   # tools/ is this script's own folder, first on sys.path

HEADER = """\
# demcal's lock file: the exact versions `make install`, `make test` and `make demo` install
# (pip reads it as constraints, `pip install -c requirements.lock`). Refresh on purpose with
# `make lock`; `tools/check_lock.py` (run by every make install) checks the venv against it.
# pyproject.toml keeps open ranges for users who `pip install demcal` into their own env.
"""


def installed(skip: str = "demcal") -> dict[str, str]:
    out = {}
    for d in metadata.distributions():
        name = d.metadata["Name"]
        if name and canonical(name) != skip:
            out[canonical(name)] = d.version
    return out


def main(path: str) -> None:
    pins = installed()
    lines = [f"{n}=={v}" for n, v in sorted(pins.items())]
    tmp = Path(path + ".tmp")
    tmp.write_text(HEADER + "\n".join(lines) + "\n")
    tmp.replace(path)
    print(f"{path}: {len(lines)} packages")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "requirements.lock")
