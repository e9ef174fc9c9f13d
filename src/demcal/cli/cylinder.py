"""``demcal cylinder CONFIG.toml --out DIR``: the lifting-cylinder AoR test (docs/cylinder.md)."""

from __future__ import annotations

from pathlib import Path

import typer


def cylinder(
    config: Path = typer.Argument(..., help="Cylinder config (TOML); see examples/cylinder_quick.toml."),
    out: Path = typer.Option(..., "--out", help="Output folder (result.json, heap_side.png, final_state.npz)."),
    preset: str | None = typer.Option(None, "--preset", help="quick | paper (overrides the file's preset)."),
    set_: list[str] = typer.Option([], "--set", help="Override a value: --set cylinder.lift_speed=0.02"),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    force: bool = typer.Option(False, "--force", help="Run even past the memory limit or the plausible ranges of the parameters."),
) -> None:
    """Fill a tube on a plate, lift it, and measure the slumped heap's AoR and the bulk density."""
    from demcal.cli._paths import out_dir
    from demcal.cli._stream import sigterm_as_exit
    from demcal.config.cylinder import load_cylinder_config
    from demcal.scenes.cylinder import result_summary, run_cylinder

    out_dir(out, "--out")
    cfg = load_cylinder_config(config, preset=preset, sets=set_, force=force)
    with sigterm_as_exit():
        res = run_cylinder(cfg, out, progress=not json_out)
    if json_out:
        from demcal.jsonio import dumps

        typer.echo(dumps(result_summary(res)))
        return
    from demcal.cli._heap_table import angle_rows, bond_row, fmt, print_table, steps_row

    rows = [
        *angle_rows(res),
        ("bulk density in the tube", fmt(res.bulk_density_kg_m3, ".1f", " kg/m³")
         + f" (fill {fmt(res.fill_height_mm, '.1f', ' mm')} high)"),
        ("particles: start / heap / ran off / in tube",
         f"{res.n_particles} / {res.n_heap} / {res.n_removed} / {res.n_in_tube}"),
        bond_row(res),
        ("stopped because", res.stopped_because),
        steps_row(res),
        ("wall time", f"{fmt(res.wall_time_s, '.1f', ' s')}"),
    ]
    print_table(f"lifting cylinder — {out}", rows, res.notes)


def register(app: typer.Typer) -> None:
    """Add ``demcal cylinder`` to the root app."""
    app.command("cylinder")(cylinder)
