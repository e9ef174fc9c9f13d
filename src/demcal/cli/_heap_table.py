"""The result table that ``demcal repose``, ``demcal cylinder`` and ``demcal drum`` print: the heap's angles
by the three methods, its shape, and the run's counts and times."""

from __future__ import annotations


def fmt(x, spec: str, unit: str = "") -> str:
    """``x`` formatted, or "n/a" when it is None or NaN."""
    return "n/a" if x is None or x != x else format(x, spec) + unit


def angle_rows(res) -> list[tuple[str, str]]:
    """The Gaussian AoR (mean, flanks, R²), the heap's shape, height/diameter and line fit."""
    fallback = (" (the fallback: cut above the inflection points)"
                if res.heap_shape == "truncated_above_inflection" else "")
    return [
        ("AoR (Gaussian, mean of flanks)", fmt(res.angle_deg, ".2f", "°")),
        ("left / right flank", f"{fmt(res.left_deg, '.2f', '°')} / {fmt(res.right_deg, '.2f', '°')}"),
        ("fit R²", fmt(res.r_squared, ".4f")),
        ("heap shape", res.heap_shape),
        ("AoR (height/diameter)", fmt(res.height_diameter_deg, ".2f", "°")),
        ("AoR (line fit, 20-80 % of the height)", fmt(res.line_fit_deg, ".2f", "°") + fallback),
    ]


def bond_row(res) -> tuple[str, str]:
    b = res.bond_number
    return ("Bond number (particle-particle / particle-wall)",
            f"{fmt(b.get('particle_particle'), '.3g')} / {fmt(b.get('particle_wall'), '.3g')}")


def steps_row(res) -> tuple[str, str]:
    return ("simulated time", f"{res.simulated_time_s:.3f} s in {res.steps} steps of {res.dt_s:.3g} s")


def print_table(title: str, rows: list[tuple[str, str]], notes: list[str]) -> None:
    """The rows as a two-column rich table on stdout, then the notes."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for k, v in rows:
        table.add_row(k, v)
    console = Console()
    console.print(table)
    for note in notes:
        console.print(f"[yellow]note:[/yellow] {note}")


def run_test_verb(*, config, out, preset, sets, force: bool, json_out: bool, load, run, rows,
                  title: str) -> None:
    """The body every test's verb shares (``demcal repose``, ``demcal cylinder``): check
    ``--out``, build the config (``load(config, preset=, sets=, force=)``), run it with a
    progress bar (SIGTERM ends it through its finally blocks), then print the result as
    JSON (``--json``) or as a table of ``rows(result)`` with its notes."""
    from demcal.cli._paths import out_dir
    from demcal.cli._stream import sigterm_as_exit, warnings_as_lines
    from demcal.scenes.instrument.record import result_summary

    out_dir(out, "--out")
    with warnings_as_lines():   # a preset the file shadows: one line
        cfg = load(config, preset=preset, sets=sets, force=force)
    with sigterm_as_exit():
        res = run(cfg, out, progress=not json_out)
    if json_out:
        import typer

        from demcal.jsonio import dumps

        typer.echo(dumps(result_summary(res)))
        return
    print_table(f"{title} — {out}", rows(res), res.notes)
