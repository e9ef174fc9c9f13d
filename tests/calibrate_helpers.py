"""Shared pieces of the calibrate tests: a tiny, honest campaign of the real repose scene."""

from __future__ import annotations

import os
import signal
import sys
import time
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


SURFACE = ROOT / "examples" / "command" / "surface.py"

FACTOR_TABLES = {
    "mu_r": (0.05, 0.2),
    "gamma": (0.03, 0.1),
    "mu_s": (0.2, 1.0),
    "mu_w": (0.3, 0.8),
}


def surface_campaign_text(*, strategy: str = "bayes", factors=("mu_r", "gamma"), target: float = 42.0,
                          args: tuple[str, ...] = (), extra: str = "", targets: str | None = None,
                          timeout_s: float = 30.0, workers: int = 2) -> str:
    """A campaign of the external-command scene on examples/command/surface.py (a known
    quadratic AoR surface plus noise; no DEM, each run a fraction of a second)."""
    argv = ", ".join(f'"{a}"' for a in ["{python}", str(SURFACE), "{params}", "{out}", *args])
    fac = "".join(f'\n[[factors]]\nname = "{n}"\nkey = "{n}"\nlow = {FACTOR_TABLES[n][0]}\n'
                  f'high = {FACTOR_TABLES[n][1]}\n' for n in factors)
    tgt = targets if targets is not None else f"[target]\nangle_deg = {target}\n"
    return (f'name = "surface"\nscene = "command"\nstrategy = "{strategy}"\nworkers = {workers}\n{extra}\n'
            f'[command]\nargv = [{argv}]\nparameters = ["mu_r", "gamma", "mu_s", "mu_w"]\n'
            f'responses = ["angle_deg", "height_diameter_deg"]\ntimeout_s = {timeout_s}\n\n'
            f'{tgt}{fac}')


def write_surface_campaign(folder: Path, name: str = "surface.toml", **kw) -> Path:
    p = Path(folder) / name
    p.write_text(surface_campaign_text(**kw))
    return p


def surface_true(mu_r, gamma, mu_s=0.6):
    """The script's noise-free AoR (degrees), as in examples/command/surface.py."""
    a = (mu_r - 0.125) / 0.075
    b = (gamma - 0.065) / 0.035
    c = (mu_s - 0.6) / 0.4
    return 40 + 6 * a + 4 * b + 1.5 * a * b - 2 * a * a - b * b + 0.5 * c


def group_processes(pgid: int) -> list[int]:
    """Pids of the live (not zombie) processes of a process group (Linux /proc)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if fields[0] != "Z" and int(fields[2]) == pgid:
            pids.append(int(d.name))
    return pids


def kill_campaign_after(proc, db: Path, n_done: int = 5, timeout: float = 150.0) -> list[int]:
    """Wait until the run store ``db`` holds ``n_done`` finished runs (or ``proc`` ends, or
    ``timeout`` s pass), then SIGKILL the campaign process only. Returns the processes of its
    group still alive 5 s later; the whole group is killed afterwards either way."""
    from demcal.calibrate.store import RunStore

    t0 = time.time()
    try:
        while time.time() - t0 < timeout and proc.poll() is None:
            time.sleep(0.2)
            if db.is_file():
                with RunStore(db) as st:
                    if st.count("done") >= n_done:
                        break
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)   # the campaign only: its workers must die with it
        proc.wait()
        deadline = time.time() + 5
        while group_processes(proc.pid) and time.time() < deadline:
            time.sleep(0.1)
        return group_processes(proc.pid)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
