"""CLI verbs of this area (`demcal repose ...`); filled in by the area's issue."""

import typer


def register(app: typer.Typer) -> None:
    """Add this area's verbs to the root app (none yet)."""
