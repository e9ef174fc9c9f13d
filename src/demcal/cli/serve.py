"""``demcal serve [DIR]``: the local web app over campaign folders (docs/serve.md)."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import typer

from demcal.errors import InputError

#: Hosts that only this machine can reach (no warning).
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def _listen(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (port 0: a free one); one-line error if it cannot."""
    if not 0 <= port <= 65535:
        raise InputError(f"--port must be 0-65535, got {port}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise InputError(f"--host {host}: cannot resolve it ({exc.strerror})") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(addr)
        sock.listen(128)
    except OSError as exc:
        sock.close()
        raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    sock.set_inheritable(False)
    return sock


def serve(
    root: Path = typer.Argument(Path("runs"), metavar="DIR", help="Folder of campaign folders (default runs/); "
                                                   "or one campaign folder."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on; anything but "
                                                          "127.0.0.1 / localhost is reachable "
                                                          "from other machines (warned)."),
    port: int = typer.Option(8765, "--port", help="TCP port (0: any free one; the URL is printed)."),
) -> None:
    """Serve a local web page: watch campaigns live, measure photos with the mouse.

    Read-only over DIR: nothing on the page runs a command or a campaign. Ctrl-C stops it.
    """
    if not root.exists():
        raise InputError(f"{root}: no such directory (give the folder that holds the campaign "
                         "folders, e.g. runs/)")
    if not root.is_dir():
        raise InputError(f"{root}: not a directory")
    import uvicorn

    from demcal.serve import create_app

    if host not in LOCAL_HOSTS:
        typer.echo(f"warning: --host {host}: the page (campaign results, photo uploads) is "
                   "reachable from other machines, without a password", err=True)
    sock = _listen(host, port)
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    typer.echo(f"demcal serve: {root.resolve()} at http://{shown}:{bound}/  (Ctrl-C stops it)")
    sys.stdout.flush()
    try:
        allowed = LOCAL_HOSTS if host in LOCAL_HOSTS else None   # another host: any name
        config = uvicorn.Config(create_app(root, allowed_hosts=allowed), log_level="warning",
                                access_log=False, lifespan="off", timeout_graceful_shutdown=2)
        uvicorn.Server(config).run(sockets=[sock])
    except KeyboardInterrupt:     # uvicorn stops gracefully, then re-raises the Ctrl-C
        pass
    finally:
        sock.close()
    typer.echo("demcal serve: stopped")


def register(app: typer.Typer) -> None:
    """Add ``demcal serve`` to the root app."""
    app.command("serve")(serve)
