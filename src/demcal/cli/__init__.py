"""The ``demcal`` command: a thin typer layer over the library.

Each area registers its verbs from its own module (``register(app)``), so the
areas stay independent. A user mistake raises :class:`demcal.errors.InputError`;
:func:`main` turns it into one line on stderr and exit code 2.
"""

from __future__ import annotations

import sys

import typer

from demcal.errors import InputError

app = typer.Typer(
    name="demcal",
    help="Calibrate DEM parameters of cohesive bulk materials from angle-of-repose tests.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)


@app.callback(invoke_without_command=True)
def _root(
    ctx: typer.Context,
    version: bool = typer.Option(False, "--version", help="Print the version and exit."),
) -> None:
    if version:
        from demcal import __version__

        typer.echo(__version__)
        raise typer.Exit()
    if ctx.invoked_subcommand is None:
        typer.echo(ctx.get_help())
        raise typer.Exit()


def _register_all() -> None:
    from demcal.cli import aor, calibrate, demo, doe, moisture, repose, simulate

    for module in (aor, doe, moisture, simulate, repose, calibrate, demo):
        module.register(app)
    from demcal.cli import serve; serve.register(app)   # noqa: E702 (demcal serve)


_register_all()


def main() -> None:
    """Entry point of the console script."""
    try:
        app()
    except InputError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as exc:
        typer.echo(f"error: {exc.strerror or exc}: {exc.filename}", err=True)
        sys.exit(2)
    except MemoryError:   # a last resort: the resource guards should have refused it before
        typer.echo("error: out of memory: the request is too large for this machine", err=True)
        sys.exit(2)
