"""The live view's web page and its JSON API, on a loopback port of its own (docs/view.md).

Routes (``ID`` is a session's public id, or ``current``: the newest live session):

* ``GET /``: the page (``page.html``); ``GET /api/sessions``: the sessions list (and a batch's overview);
* ``GET /api/sessions/ID``: the session's status and timeline; ``.../events``: the same as it happens
  (server-sent events; an open stream is what "watched" means); ``.../frame.png``: the latest frame;
* ``POST /api/sessions/ID/note`` ``{"text": ...}``, ``.../pause``, ``.../resume``, ``.../end-try``,
  ``.../camera`` ``{"camera": ...}``: the operator's steering (JSON bodies only);
* ``GET /files/ID/PATH``: a finished session's recordings; ``/report/...``: a batch's report.

Only requests whose Host is this loopback address are answered (no DNS rebinding), and a POST must
be JSON with no Origin or this page's own: another web page cannot steer a session.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import sys
from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Any, Protocol

import anyio
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response, StreamingResponse
from starlette.routing import Route

from faea.server.live.hub import SessionLive, SteeringError

PAGE = Path(__file__).with_name("page.html")
KEEPALIVE_S = 15.0
NO_STORE = {"cache-control": "no-store"}
LOOPBACK = "127.0.0.1"


class Sessions(Protocol):
    """What the page shows: a live server's `LiveHub`, or a finished folder's `faea.server.live.folder`."""

    sessions: dict[str, SessionLive]

    def get(self, session_id: str | None) -> SessionLive: ...


def view_app(hub: Sessions, port_of: Any, overview: Any = None, files: Any = None, replay: Any = None) -> Starlette:
    """The page's app over `hub`; `port_of()` is the bound port (for the Host check); `overview()` a batch's
    overview; `files(session, path)` the file of a finished session a page may load (None: refused);
    `replay(session, try, t, camera)` (async) a finished try's frame at step t, by deterministic replay."""
    routes = _Routes(hub, port_of, overview, files, replay)
    return Starlette(
        routes=[
            Route("/", routes.guarded(routes.page)),
            Route("/api/sessions", routes.guarded(routes.listing)),
            Route("/api/sessions/{sid}", routes.guarded(routes.one)),
            Route("/api/sessions/{sid}/frame.png", routes.guarded(routes.frame)),
            Route("/api/sessions/{sid}/events", routes.guarded(routes.events)),
            Route("/api/sessions/{sid}/replay.png", routes.guarded(routes.replayed)),
            Route("/api/sessions/{sid}/{action}", routes.guarded(routes.steer), methods=["POST"]),
            Route("/files/{sid}/{path:path}", routes.guarded(routes.file)),
        ]
    )


class _Routes:
    def __init__(self, hub: Sessions, port_of: Any, overview: Any, files: Any, replay: Any) -> None:
        self.hub, self.port_of, self.overview, self.files, self.replay = hub, port_of, overview, files, replay

    def guarded(self, endpoint: Any) -> Any:
        """`endpoint` behind the Host and Origin rules, its lookups and refusals answered as JSON errors."""

        async def answer(request: Request) -> Response:
            if refusal := self.refusal(request):
                return refusal
            try:
                return await endpoint(request)
            except LookupError as exc:
                return JSONResponse({"error": str(exc)}, 404)
            except SteeringError as exc:
                return JSONResponse({"error": str(exc)}, 400)

        return answer

    def refusal(self, request: Request) -> Response | None:
        port = self.port_of()
        hosts = {f"{LOOPBACK}:{port}", f"localhost:{port}", f"[::1]:{port}"}
        if request.headers.get("host") not in hosts:
            return JSONResponse({"error": "this view answers only on its loopback address"}, 421)
        if request.method == "POST":
            origin = request.headers.get("origin")
            if origin is not None and origin.removeprefix("http://") not in hosts:
                return JSONResponse({"error": "steering is refused from another origin"}, 403)
            if request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
                return JSONResponse({"error": "send a JSON body (content-type: application/json)"}, 415)
        return None

    def session_of(self, request: Request) -> SessionLive:
        wanted = request.path_params["sid"]
        return self.hub.get(None if wanted == "current" else wanted)

    async def page(self, _: Request) -> Response:
        return Response(PAGE.read_text(), media_type="text/html; charset=utf-8")

    async def listing(self, _: Request) -> Response:
        body: dict[str, Any] = {"sessions": [live.summary() for live in self.hub.sessions.values()]}
        if self.overview is not None:
            body["batch"] = self.overview()
        return JSONResponse(body, headers=NO_STORE)

    async def one(self, request: Request) -> Response:
        return JSONResponse(self.session_of(request).snapshot(), headers=NO_STORE)

    async def frame(self, request: Request) -> Response:
        live = self.session_of(request)
        if live.frame is None:
            raise LookupError("no frame yet: frames come once the session has reset and is watched")
        return Response(live.frame.image.data, media_type="image/png", headers=NO_STORE)

    async def replayed(self, request: Request) -> Response:
        if self.replay is None:
            raise LookupError("a live session's frames are its own: replayed frames are for finished folders")
        query = request.query_params
        try:
            try_index, t = int(query["try"]), int(query["t"])
        except (KeyError, ValueError):
            raise SteeringError("give try=<try number>&t=<control step> (integers)") from None
        png, at = await self.replay(self.session_of(request).id, try_index, t, query.get("camera"))
        return Response(png, media_type="image/png", headers={**NO_STORE, "x-faea-step": str(at)})

    async def events(self, request: Request) -> Response:
        stream = _stream(self.session_of(request))
        return StreamingResponse(stream, media_type="text/event-stream", headers=NO_STORE)

    async def steer(self, request: Request) -> Response:
        live = self.session_of(request)
        _steer(live, request.path_params["action"], await _json_body(request))
        return JSONResponse({"ok": True, "session": live.id, "status": live.snapshot()["status"]})

    async def file(self, request: Request) -> Response:
        found = self.files(request.path_params["sid"], request.path_params["path"]) if self.files else None
        if found is None:
            raise LookupError("no such file in this view")
        return FileResponse(found)


ACTIONS = ("note", "pause", "resume", "end-try", "camera")


def _steer(live: SessionLive, action: str, body: dict[str, Any]) -> None:
    if live.session is None and action != "camera":
        raise SteeringError("this session has finished: it can be watched, not steered")
    if action == "note":
        live.note(str(body.get("text", "")))
    elif action == "pause":
        live.pause()
    elif action == "resume":
        live.resume()
    elif action == "end-try":
        live.end_try()
    elif action == "camera":
        live.set_camera(str(body.get("camera", "")))
    else:
        raise SteeringError(f"unknown action {action[:40]!r}; valid: {', '.join(ACTIONS)}")


async def _json_body(request: Request) -> dict[str, Any]:
    raw = await request.body()
    if len(raw) > 16384:
        raise SteeringError("the body is over 16 KiB")
    try:
        body = json.loads(raw or b"{}")
    except json.JSONDecodeError:
        raise SteeringError("the body is not JSON") from None
    if not isinstance(body, dict):
        raise SteeringError('the body is a JSON object, e.g. {"text": "..."}')
    return body


async def _stream(live: SessionLive) -> AsyncIterator[str]:
    """Server-sent events: the snapshot first, then each event; the stream being open is the watching."""
    queue = live.subscribe()
    try:
        yield "retry: 1000\n\n"
        yield f"data: {json.dumps({'type': 'snapshot', 'snapshot': live.snapshot()}, default=str)}\n\n"
        while True:
            try:
                event = await asyncio.wait_for(queue.get(), KEEPALIVE_S)
            except asyncio.TimeoutError:
                yield ": keepalive\n\n"
                continue
            if event is None:  # the view is shutting down
                return
            yield f"data: {json.dumps(event, default=str)}\n\n"
    finally:
        live.unsubscribe(queue)


def bind(port: int) -> socket.socket:
    """The view's listening socket on loopback (`port` 0: one the system picks)."""
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        listener.bind((LOOPBACK, port))
    except OSError as exc:
        listener.close()
        raise OSError(
            f"the live view cannot listen on {LOOPBACK}:{port} ({exc.strerror}); pick another --view-port"
        ) from None
    listener.listen(64)
    return listener


class ViewServer:
    """The page's server on `listener`: `serve` prints its ``view: URL`` line on stderr and serves until
    `stop` (which ends the open event streams, then the server, within a second or two)."""

    def __init__(self, app: Starlette, listener: socket.socket, hubs: list[Any]) -> None:
        self.app, self.listener, self.hubs = app, listener, hubs
        self._server: Any = None
        self._done = anyio.Event()

    @property
    def url(self) -> str:
        host, port = self.listener.getsockname()[:2]
        return f"http://{host}:{port}/"

    async def serve(self, announce: bool = True) -> None:
        if announce:
            print(f"view: {self.url}", file=sys.stderr, flush=True)
        try:
            await _serve(self, self.app, self.listener)
        finally:
            self._done.set()

    async def stop(self, timeout: float = 3.0) -> None:
        for hub in self.hubs:
            for live in hub.sessions.values():
                live.close_streams()
        if self._server is not None:
            self._server.should_exit = True
            with anyio.move_on_after(timeout):
                await self._done.wait()


async def _serve(owner: ViewServer, app: Starlette, listener: socket.socket) -> None:
    import uvicorn

    class Server(uvicorn.Server):
        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:  # the process serving the tools owns its signals
            yield

    config = uvicorn.Config(app, log_level="warning", server_header=False, lifespan="off")
    owner._server = Server(config)
    await owner._server.serve(sockets=[listener])
