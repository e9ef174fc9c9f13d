"""What every LAMMPS run of the benchmarks shares: the library path and the input's header.

- :func:`ensure_library_path`: the PyPI ``lammps`` wheel links the MPI library of the
  ``mpich`` wheel, which lives in the venv's ``lib/``; the dynamic loader reads
  ``LD_LIBRARY_PATH`` only at process start, so a script that loads LAMMPS re-executes
  itself once with that folder on it.
- :func:`granular_header`: the opening of a granular input (SI units, spheres, a fixed
  box, ``newton off`` with ghost velocities, a data file, a binned neighbour list rebuilt
  on every check, ``pair_style granular`` with one ``pair_coeff``), used by
  ``bench_engine.py`` (dense packing) and ``cross_lammps/lammps_side.py`` (heap for heap).

``cross_lammps/force_for_force.py`` builds its two-sphere box by commands (no data file)
and ``examples/command/lammps_aor.py`` is a self-contained example a user copies, so they
write their own headers (docs/design.md, "Duplicates kept").
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


def venv_lib() -> str:
    """The running venv's ``lib/`` (where the mpich wheel puts ``libmpi.so``)."""
    return str(Path(sys.executable).parent.parent / "lib")


def ensure_library_path() -> None:
    """Re-exec this process with the venv's lib/ on LD_LIBRARY_PATH (and one OpenMP
    thread unless set), once; returns at once when it is already there."""
    lib = venv_lib()
    if lib not in os.environ.get("LD_LIBRARY_PATH", "").split(os.pathsep):
        env = dict(os.environ)
        env["LD_LIBRARY_PATH"] = lib + os.pathsep + env.get("LD_LIBRARY_PATH", "")
        env.setdefault("OMP_NUM_THREADS", "1")
        os.execve(sys.executable, [sys.executable, *sys.argv], env)


def granular_header(title: str, data_file: str, skin: float, model: str) -> str:
    """The first lines of a granular input, ending with ``pair_coeff * * model``.

    ``skin`` is the neighbour skin (m), written with 6 significant digits; ``model`` the
    ``pair_style granular`` coefficients (``jkr ... damping ... tangential ... rolling ...``).
    """
    return f"""# {title}
units si
atom_style sphere
atom_modify map array
boundary f f f
newton off
comm_modify vel yes
read_data {data_file}
neighbor {skin:.6g} bin
neigh_modify delay 0 every 1 check yes
pair_style granular
pair_coeff * * {model}
"""
