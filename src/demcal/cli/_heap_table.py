"""The result table that ``demcal repose`` and ``demcal cylinder`` print: the heap's angles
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
