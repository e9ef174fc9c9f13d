"""``demcal simulate SCENE.toml --out DIR``: run an explicit scene (DESIGN §8).

A thin layer: :func:`demcal.config.scene.load_scene` checks the file,
:func:`~demcal.config.scene.build_simulation` builds the engine objects, and
``Simulation.run`` writes ``DIR/trajectory.npz``, ``DIR/vtk/`` and ``DIR/result.json``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import typer

from demcal.cli._paths import out_dir
from demcal.errors import SimulationError
from demcal.jsonio import dumps


def run_scene(scene_path: Path, out: Path, *, progress: bool = True, force: bool = False) -> dict:
    """Run the scene file ``scene_path`` into ``out`` and return the content of result.json.

    ``force`` lifts the resource guards (memory, step and frame counts, disk space).
    """
    from demcal.config.scene import build_simulation, load_scene
    from demcal.dem.io import write_result_json
    from demcal.resources import FRAME_BYTES_PER_PARTICLE, check_disk

    out_dir(out, "--out")
    scene = load_scene(scene_path, force=force)
    settings = scene.simulation
    n_frames = settings.t_end / settings.output_interval + 1
    per_particle = FRAME_BYTES_PER_PARTICLE if settings.vtu else 72
    check_disk(n_frames * scene.n_particles * per_particle, out,
               f"{n_frames:.0f} frames of {scene.n_particles} particles", force=force,
               hint="use a larger output_every (or --force)")
    sim = build_simulation(scene)
    out.mkdir(parents=True, exist_ok=True)
    try:
        run = sim.run(
            settings.t_end,
            output_every=settings.output_interval,
            out_dir=out,
            progress=progress,
            vtu=settings.vtu,
            checkpoint_every=settings.checkpoint_every,
        )
    except SimulationError as exc:
        raise blown_up(sim, exc, out, scene_path) from None
    result_path = out / "result.json"
    result: dict = {}
    if result_path.is_file():  # the engine's own record; keep what it says and add ours
        try:
            result = json.loads(result_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            result = {}
    result.update(dataclasses.asdict(run) if dataclasses.is_dataclass(run) else dict(run))
    result.update(
        scene=str(scene_path),
        dt=float(sim.dt),
        rolling_model=settings.rolling_model,
        t_end=settings.t_end,
        output_every=settings.output_interval,
        outputs={"trajectory": "trajectory.npz", "vtk": "vtk/particles.pvd"},
    )
    write_result_json(result_path, result)
    return result


def _culprit(sim) -> tuple[int | None, str]:
    """The particle a blown-up run points at: the first with a non-finite state, else the
    fastest one; its index in the scene's order (explicit particles, then lattices)."""
    import numpy as np

    try:
        active = np.asarray(sim._active, dtype=bool)
        x = np.asarray(sim._x, dtype=float)[active]
        v = np.asarray(sim._v, dtype=float)[active]
        order = np.asarray(sim._ids)[active]
    except (AttributeError, IndexError, ValueError):   # no such arrays: no particle to name
        return None, ""
    if x.size == 0:
        return None, ""
    bad = ~(np.isfinite(x).all(axis=1) & np.isfinite(v).all(axis=1))
    if bad.any():
        i, why = int(np.flatnonzero(bad)[0]), "non-finite position or velocity"
    else:
        speed = np.hypot(np.hypot(v[:, 0], v[:, 1]), v[:, 2])   # no overflow at 1e300
        i, why = int(np.argmax(speed)), f"fastest, {float(speed.max()):.3g} m/s"
    if order is not None:
        try:
            i = int(np.asarray(order)[i])
        except (IndexError, ValueError, TypeError):
            pass
    return i, why


def blown_up(sim, exc: SimulationError, out: Path, scene_path: Path) -> SimulationError:
    """A blown-up run as a result: ``result.json`` says so (reason, step, time, particle),
    ``trajectory.npz`` and ``vtk/`` of the run are removed (their last frames are garbage;
    a checkpoint is kept), and the returned error is one line for the exit-1 message."""
    import shutil

    from demcal.dem.io import write_result_json

    particle, why = _culprit(sim)
    step = int(getattr(sim, "step_count", 0))
    t = float(getattr(sim, "time", float("nan")))
    reason = str(exc).splitlines()[0] if str(exc) else "simulation blew up"
    who = f"; particle {particle} ({why})" if particle is not None else ""
    for name in ("trajectory.npz",):
        (out / name).unlink(missing_ok=True)
    shutil.rmtree(out / "vtk", ignore_errors=True)
    try:
        write_result_json(out / "result.json", {
            "status": "blew_up", "error": reason, "step": step, "time_s": t,
            "particle": particle, "particle_reason": why or None, "scene": str(scene_path),
            "outputs": {"checkpoint": "checkpoint.npz"} if (out / "checkpoint.npz").exists() else {}})
    except OSError:
        pass
    return SimulationError(f"{reason}{who}")


def register(app: typer.Typer) -> None:
    """Add ``demcal simulate`` to the root app."""

    @app.command("simulate")
    def simulate(
        scene: Path = typer.Argument(..., help="Scene file (TOML); see docs/simulate.md."),
        out: Path = typer.Option(..., "--out", "-o", help="Output directory (created)."),
        as_json: bool = typer.Option(False, "--json", help="Print result.json to stdout."),
        progress: bool = typer.Option(
            True, "--progress/--no-progress", help="Show a progress bar (off with --json)."
        ),
        force: bool = typer.Option(
            False, "--force", help="Run even beyond the memory, step, frame and disk limits and the plausible ranges of the parameters."
        ),
    ) -> None:
        """Run a DEM scene: trajectory.npz, a VTU series (vtk/) and result.json in OUT."""
        from demcal.cli._stream import sigterm_as_exit, warnings_as_lines

        # The engine's advice (e.g. too few steps per contact) as one line, not a trace;
        # SIGTERM ends the run through its finally blocks (no temporary files left).
        with warnings_as_lines(), sigterm_as_exit():
            try:
                result = run_scene(scene, out, progress=progress and not as_json, force=force)
            except SimulationError as exc:
                typer.echo(f"error: {exc}", err=True)
                sys.exit(1)
        if as_json:
            typer.echo(dumps(result))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"demcal simulate {scene}", show_header=False)
        for key, label, fmt in (
            ("steps", "steps", "{:d}"),
            ("simulated_time_s", "simulated time (s)", "{:.6g}"),
            ("wall_time_s", "wall time (s)", "{:.3g}"),
            ("dt", "time step (s)", "{:.3g}"),
            ("n_particles", "particles", "{:d}"),
            ("n_removed", "removed (left the domain)", "{:d}"),
            ("stopped_because", "stopped because", "{}"),
            ("rolling_model", "rolling friction model", "{}"),
        ):
            if key in result and result[key] is not None:
                table.add_row(label, fmt.format(result[key]))
        table.add_row("output", str(out))
        Console().print(table)
