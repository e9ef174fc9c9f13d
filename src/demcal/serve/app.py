"""The ASGI app of ``demcal serve`` (Starlette): pages, the JSON API and the files under DIR.

Routes (docs/serve.md):

- ``GET /``, ``GET /campaign/<name>``, ``GET /campaign/<name>/live`` (the page's live part),
  ``GET /photos``: HTML;
- ``GET /api/campaigns``, ``GET /api/campaign/<name>``, ``POST /api/aor``: JSON;
- ``GET /file/<name>/<path>``: a file of a campaign folder (figures, the report, a run's
  ``heap_side.png``), only under that folder (:func:`demcal.serve.paths.safe_file`);
- ``GET /static/<file>``: the app's own JavaScript.

Nothing here starts a process, runs a command or writes into DIR. Errors are 4xx with one
line (``{"error": ...}`` for the API, a short page otherwise).
"""

from __future__ import annotations

from pathlib import Path

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, Response
from starlette.routing import Route

from demcal.errors import InputError
from demcal.jsonio import dumps
from demcal.serve import pages
from demcal.serve.campaigns import campaign_detail, campaign_summary, find_campaigns
from demcal.serve.paths import NotUnderRoot, safe_file
from demcal.serve.photos import MAX_PHOTOS, MAX_UPLOAD_BYTES, UploadError, measure_uploads

__all__ = ["create_app", "JSONResponse"]

STATIC = Path(__file__).resolve().parent / "static"
STATIC_FILES = {"campaign.js": "text/javascript", "photos.js": "text/javascript"}


class JSONResponse(Response):
    """Strict JSON (NaN and inf as null) through :func:`demcal.jsonio.dumps`."""

    media_type = "application/json"

    def render(self, content) -> bytes:
        return dumps(content, indent=None).encode("utf-8")


class _TooLarge(Exception):
    pass


class _LimitedReceive:
    """An ASGI ``receive`` that stops a request body at ``limit`` bytes."""

    def __init__(self, receive, limit: int):
        self._receive, self._limit, self._n = receive, limit, 0

    async def __call__(self):
        msg = await self._receive()
        if msg.get("type") == "http.request":
            self._n += len(msg.get("body", b""))
            if self._n > self._limit:
                raise _TooLarge()
        return msg


def host_name(header: str) -> str:
    """The host of a ``Host`` header, without the port (``[::1]:8765`` → ``::1``)."""
    h = header.strip().lower()
    if h.startswith("["):
        return h[1:h.find("]")] if "]" in h else h
    return h.rsplit(":", 1)[0] if h.count(":") == 1 else h


class _HostCheck:
    """Refuse (400) a request whose ``Host`` is not one of ``allowed``: a page of another
    site that re-points its name at 127.0.0.1 (DNS rebinding) cannot read the campaigns."""

    def __init__(self, app, allowed: frozenset[str]):
        self.app, self.allowed = app, allowed

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            host = dict(scope.get("headers") or []).get(b"host", b"").decode("latin-1")
            if host_name(host) not in self.allowed:
                resp = JSONResponse({"error": f"Host {host!r} is not served: open the page as "
                                              "http://127.0.0.1:PORT/ (or start demcal serve "
                                              "with --host)"}, status_code=400)
                await resp(scope, receive, send)
                return
        await self.app(scope, receive, send)


def create_app(root: str | Path, *, allowed_hosts: tuple[str, ...] | None = None):
    """The app serving the campaign folders under ``root`` (which must exist).

    ``allowed_hosts``: the host names a request's ``Host`` header may carry (``demcal
    serve`` passes 127.0.0.1, localhost and ::1 when it listens locally); None: any.
    """
    root = Path(root).resolve()

    def _is_api(request: Request) -> bool:
        return request.url.path.startswith("/api/")

    def _campaign(name: str) -> tuple[str, Path]:
        found = find_campaigns(root)
        if name not in found:
            raise HTTPException(404, f"no campaign {name!r} under {root}")
        return name, found[name]

    def _summaries() -> list[dict]:
        return [campaign_summary(n, d) for n, d in find_campaigns(root).items()]

    async def index(request: Request) -> Response:
        summaries = await run_in_threadpool(_summaries)
        return HTMLResponse(pages.campaigns_page(str(root), summaries))

    async def api_campaigns(request: Request) -> Response:
        return JSONResponse({"root": str(root), "campaigns": await run_in_threadpool(_summaries)})

    async def api_campaign(request: Request) -> Response:
        name, d = await run_in_threadpool(_campaign, request.path_params["name"])
        return JSONResponse(await run_in_threadpool(campaign_detail, name, d))

    async def campaign(request: Request) -> Response:
        name, d = await run_in_threadpool(_campaign, request.path_params["name"])
        return HTMLResponse(pages.campaign_page(await run_in_threadpool(campaign_detail, name, d)))

    async def campaign_live(request: Request) -> Response:
        name, d = await run_in_threadpool(_campaign, request.path_params["name"])
        return HTMLResponse(pages.campaign_live(await run_in_threadpool(campaign_detail, name, d)),
                            headers={"Cache-Control": "no-store"})

    async def file(request: Request) -> Response:
        path = request.path_params["path"]
        found = await run_in_threadpool(find_campaigns, root)
        # the longest campaign name that is a folder prefix of the path
        for name in sorted(found, key=len, reverse=True):
            if path.startswith(name + "/"):
                try:
                    real = safe_file(found[name], path[len(name) + 1:])
                except NotUnderRoot:
                    break
                return FileResponse(real, headers={"Cache-Control": "no-cache"})
        raise HTTPException(404, "no such file under the served folder")

    async def static(request: Request) -> Response:
        name = request.path_params["name"]
        if name not in STATIC_FILES:
            raise HTTPException(404, "no such file")
        return FileResponse(STATIC / name, media_type=STATIC_FILES[name])

    async def photos(request: Request) -> Response:
        from demcal.aor.image import MAX_PIXELS
        from demcal.serve.photos import supports_force

        return HTMLResponse(pages.photos_page(MAX_UPLOAD_BYTES / 2**20, MAX_PHOTOS,
                                              MAX_PIXELS / 1e6, force=supports_force()))

    async def api_aor(request: Request) -> Response:
        length = request.headers.get("content-length")
        if length is not None and length.isdigit() and int(length) > MAX_UPLOAD_BYTES:
            return _too_large()
        ctype = request.headers.get("content-type", "")
        if not ctype.startswith("multipart/form-data"):
            return JSONResponse({"error": "send the photos as multipart/form-data (field "
                                          "'photos') with the options as form fields"},
                                status_code=415)
        limited = Request(request.scope, _LimitedReceive(request.receive, MAX_UPLOAD_BYTES))
        try:
            form = await limited.form(max_files=MAX_PHOTOS + 1, max_fields=100,
                                      max_part_size=64 * 1024)
        except _TooLarge:
            return _too_large()
        try:
            files, fields = [], {}
            for key, value in form.multi_items():
                if isinstance(value, str):
                    fields.setdefault(key, []).append(value)
                elif key == "photos":
                    files.append((value.filename, await value.read()))
                else:
                    return JSONResponse({"error": f"unexpected file in field {key!r}; send "
                                                  "photos in the field 'photos'"},
                                        status_code=400)
        finally:
            await form.close()
        want_plot = fields.pop("plot", ["0"])[-1].strip().lower() in ("1", "true", "on", "yes")
        try:
            status, result = await run_in_threadpool(measure_uploads, files, fields,
                                                     plot=want_plot)
        except UploadError as exc:
            return JSONResponse({"error": exc.message}, status_code=exc.status)
        except InputError as exc:
            return JSONResponse({"error": str(exc)}, status_code=422)
        return JSONResponse(result, status_code=status)

    def _too_large() -> Response:
        return JSONResponse({"error": f"upload too large: at most {MAX_UPLOAD_BYTES / 2**20:.0f} "
                                      "MB in one request"}, status_code=413)

    async def http_error(request: Request, exc: Exception) -> Response:
        status = getattr(exc, "status_code", 500)
        detail = getattr(exc, "detail", None) or "error"
        if _is_api(request):
            return JSONResponse({"error": detail}, status_code=status)
        return HTMLResponse(pages.error_page(status, detail), status_code=status)

    async def input_error(request: Request, exc: Exception) -> Response:
        if _is_api(request):
            return JSONResponse({"error": str(exc)}, status_code=422)
        return HTMLResponse(pages.error_page(422, str(exc)), status_code=422)

    routes = [
        Route("/", index),
        Route("/photos", photos),
        Route("/api/campaigns", api_campaigns),
        Route("/api/campaign/{name:path}", api_campaign),
        Route("/api/aor", api_aor, methods=["POST"]),
        Route("/campaign/{name:path}/live", campaign_live),
        Route("/campaign/{name:path}", campaign),
        Route("/file/{path:path}", file),
        Route("/static/{name}", static),
    ]
    app = Starlette(routes=routes, exception_handlers={HTTPException: http_error,
                                                       InputError: input_error})
    if allowed_hosts is None:
        return app
    return _HostCheck(app, frozenset(h.lower() for h in allowed_hosts))
