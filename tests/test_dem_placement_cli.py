"""Bad starting positions in a scene file: one line ``error:`` naming the particle, exit 2.

The engine's one placement check (:mod:`demcal.dem.placement`), seen through
``demcal simulate``: two particles at one position, a 25 % overlap, a particle outside the
domain box, a particle behind a plane wall.
"""

from __future__ import annotations

import pytest

from test_cli_simulate import bounce_scene, demcal, write_toml


def _ball(position):
    return dict(material="rubber", radius=0.01, position=position, velocity=[0.0, 0.0, 0.0])


CASES = {
    "same position": (lambda d: d["particles"].append(_ball([0.0, 0.0, 0.11])),
                      "particles 0 and 1 are at the same position"),
    "25 % overlap": (lambda d: d["particles"].append(_ball([0.0175, 0.0, 0.11])),
                     "particles 0 and 1 overlap by 25 % of the smaller radius"),
    "outside the domain": (lambda d: (d["simulation"].update(domain_min=[-0.5, -0.5, -0.5],
                                                             domain_max=[0.5, 0.5, 0.5]),
                                      d["particles"].append(_ball([0.8, 0.0, 0.11]))),
                           "particle 1 at (0.8, 0, 0.11) m is outside the domain box"),
    "behind a plane": (lambda d: d["particles"].append(_ball([0.1, 0.0, -0.05])),
                       "particle 1 is behind plane wall 0"),
}


# two through the CLI (a subprocess each); all four messages: test_dem_insert.py
@pytest.mark.parametrize("case", ["same position", "behind a plane"])
def test_bad_start_one_line_exit_2(tmp_path, case):
    mutate, message = CASES[case]
    data = bounce_scene()
    mutate(data)
    path = write_toml(tmp_path / "bad.toml", data)
    proc = demcal("simulate", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert message in lines[0], lines[0]
    assert "Traceback" not in proc.stderr
