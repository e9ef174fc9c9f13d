"""examples/command/lammps_aor.py through the command scene: LAMMPS pours, demcal measures.

Runs when LAMMPS is installed (``pip install lammps mpich``: the ``lmp`` executable on the
PATH or beside this Python); with ``DEMCAL_REQUIRE_LAMMPS=1`` (CI) a missing LAMMPS fails
instead of skipping. A small pour (600 spheres, 1 s of simulated time: about 50 s of one
core) of the quick preset's material with rolling friction 0.2, so that the spheres build
a heap the Gaussian method measures on the 40 mm disc (26.9°, R² 0.98 on the machine where
it was written; a few spheres roll off, some are still in the funnel at 1 s).
"""

from __future__ import annotations

import math
import os
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "command" / "lammps_aor.py"
N_SPHERES = 600


def _lmp() -> str | None:
    return shutil.which("lmp") or shutil.which("lmp", path=str(Path(sys.executable).parent))


if _lmp() is None and os.environ.get("DEMCAL_REQUIRE_LAMMPS") != "1":
    pytest.skip("LAMMPS not installed (pip install lammps mpich)", allow_module_level=True)


def test_lammps_example_gives_a_heap_and_an_angle(tmp_path):
    assert _lmp() is not None, "DEMCAL_REQUIRE_LAMMPS=1 but no lmp (pip install lammps mpich)"
    from demcal.config.campaign import CommandSettings
    from demcal.scenes.command import SCENE

    keys = ["particle_particle.static_friction", "particle_particle.rolling_friction",
            "particle_particle.surface_energy"]
    settings = CommandSettings(
        argv=["{python}", "command/lammps_aor.py", "{params}", "{out}",
              "--count", str(N_SPHERES), "--t-end", "1.0"],
        parameters=keys, disc_diameter=0.04, pixel_mm=0.25, timeout_s=600)
    config = SCENE.run_config(settings, ROOT / "examples", dict(zip(keys, (0.6, 0.2, 0.05))),
                              seed=7)
    out = tmp_path / "run"
    summary = SCENE.run(config, out)

    assert (out / "in.aor").is_file() and (out / "log.lammps").is_file()
    assert summary["source"] == "dump.heap"
    # the heap: most of the poured spheres lie on the disc (a few may roll off or hang on
    # in the funnel)
    assert summary["n_particles"] <= N_SPHERES
    assert summary["n_heap"] >= 0.7 * N_SPHERES, summary
    assert (out / "heap_side.png").is_file()
    # and the angles: the Gaussian's, height/diameter and the line fit, all heap-like
    angle = summary["responses"]["angle_deg"]
    assert angle is not None, summary["refused"]
    assert 10.0 < angle < 75.0
    assert summary["aor"]["r_squared"] > 0.9
    hd = summary["responses"]["height_diameter_deg"]
    assert hd is not None and math.isfinite(hd) and 5.0 < hd < angle + 20.0
    # shown by pytest -rP (also under xdist) or -s, and by .ci/run (DEMCAL_CI_REPORT)
    line = (f"LAMMPS example through the command scene: {summary['n_heap']} spheres on the "
            f"disc, angle_deg = {angle:.1f} (R² {summary['aor']['r_squared']:.3f}), "
            f"height_diameter_deg = {hd:.1f}, {summary['wall_time_s']:.0f} s")
    print(line)
    if os.environ.get("DEMCAL_CI_REPORT"):
        with open(os.environ["DEMCAL_CI_REPORT"], "a", encoding="utf-8") as fh:
            fh.write(line + "\n")
