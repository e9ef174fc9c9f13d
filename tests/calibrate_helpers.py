"""Shared pieces of the calibrate tests: a tiny, honest campaign of the real repose scene."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable

# ~300 spheres on a 24 mm disc: 2-5 s per DEM run on one core
TINY_SETS = [
    "particles.count=300",
    "disc.diameter=0.024",
    "funnel.top_diameter=0.03",
    "funnel.outlet_diameter=0.014",
    "funnel.height=0.02",
    "funnel.outlet_height=0.025",
    "run.t_end=1.0",
    "run.settled_hold_time=0.03",
    "measurement.pixel_mm=0.25",
]

TINY_CAMPAIGN = """
name = "tiny"
alpha = 0.10
response = "height_diameter_deg"
workers = 2

[base]
preset = "quick"
set = {sets}

[target]
angle_deg = 40.0

[[factors]]
name = "pp_static_friction"
key = "particle_particle.static_friction"
low = 0.2
high = 1.0

[[factors]]
name = "pp_rolling_friction"
key = "particle_particle.rolling_friction"
low = 0.05
high = 0.2

[[factors]]
name = "surface_energy"
key = "particle_particle.surface_energy"
unit = "J/m^2"
low = 0.03
high = 0.1

[screening]
runs = 8
seed = 1

[response_surface]
center_points = 2
seed = 2

[verification]
solutions = 1
replicates = 1
seed = 3
"""


def tiny_campaign_text() -> str:
    sets = "[" + ", ".join(f'"{s}"' for s in TINY_SETS) + "]"
    return TINY_CAMPAIGN.format(sets=sets)


def write_tiny_campaign(folder: Path, name: str = "tiny.toml") -> Path:
    p = Path(folder) / name
    p.write_text(tiny_campaign_text())
    return p


def cli_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env
