"""The live view's web page and its JSON API, on a loopback port of its own (docs/view.md).

Routes (``ID`` is a session's public id, or ``current``: the newest live session the caller may see):

* ``GET /login?code=...``: a one-time login link, traded for the view's cookie (`faea.server.live.access`);
* ``GET /``: the page (``page.html``); ``GET /api/sessions``: the sessions list (and a batch's overview);
* ``GET /api/sessions/ID``: the session's status and timeline; ``.../events``: the same as it happens
  (server-sent events; an open stream is what "watched" means); ``.../frame.png``: the latest frame;
* ``POST /api/sessions/ID/note`` ``{"text": ...}``, ``.../pause``, ``.../resume``, ``.../end-try``,
  ``.../camera`` ``{"camera": ...}``: the operator's steering (JSON bodies only, at most `MAX_BODY` bytes);
* ``POST /api/login-link``: a new one-time login link for the caller;
* ``GET /files/ID/PATH``: a finished session's recordings; ``/report/...``: a batch's report.

Every request but ``/login`` needs a credential (its cookie, or a bearer view key or MCP token); a
caller sees and steers only its principal's sessions (the operator's: all). Only requests whose Host is
this loopback address are answered (no DNS rebinding), and a POST must be JSON with no Origin or this
page's own: another web page cannot steer a session.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any, Protocol

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response, StreamingResponse
from starlette.routing import Route

from faea.server.live.access import Principal, TokenVerifier, ViewAccess
from faea.server.live.serving import LOOPBACK, ViewServer, bind
from faea.server.live.session_live import SessionLive, SteeringError

__all__ = ["LOOPBACK", "ViewServer", "bind", "view_app"]

PAGE = Path(__file__).with_name("page.html")
KEEPALIVE_S = 15.0
NO_STORE = {"cache-control": "no-store"}
MAX_BODY = 16384
# What a served file may do: nothing with this origin's rights (a report's HTML runs in a sandbox).
FILE_HEADERS = {"content-security-policy": "sandbox", "x-content-type-options": "nosniff"}
LOGIN_NEEDED = (
    "this live view needs a login: open the one-time link its `view:` line printed, or make a new one with "
    "`faea view-link {url}` (as the user who started it), or send 'Authorization: Bearer <your MCP token>'"
)


class Sessions(Protocol):
    """What the page shows: a live server's `LiveHub`, or a finished folder's `faea.server.live.folder`."""

    sessions: dict[str, SessionLive]


def view_app(
    hub: Sessions,
    port_of: Any,
    overview: Any = None,
    files: Any = None,
    replay: Any = None,
    verifier: TokenVerifier | None = None,
) -> Starlette:
    """The page's app over `hub`; `port_of()` is the bound port (for the Host check); `overview()` a batch's
    overview; `files(session, path)` the file of a finished session a page may load (None: refused);
    `replay(session, try, t, camera)` (async) a finished try's frame at step t, by deterministic replay;
    `verifier` the MCP server's bearer tokens, each of which sees its own sessions (None: the operator only)."""
    access = ViewAccess(verifier)
    routes = _Routes(hub, port_of, access, overview, files, replay)
    app = Starlette(
        routes=[
            Route("/login", routes.login),
            Route("/", routes.guarded(routes.page)),
            Route("/api/sessions", routes.guarded(routes.listing)),
            Route("/api/login-link", routes.guarded(routes.new_link), methods=["POST"]),
            Route("/api/sessions/{sid}", routes.guarded(routes.one)),
            Route("/api/sessions/{sid}/frame.png", routes.guarded(routes.frame)),
            Route("/api/sessions/{sid}/events", routes.guarded(routes.events)),
            Route("/api/sessions/{sid}/replay.png", routes.guarded(routes.replayed)),
            Route("/api/sessions/{sid}/{action}", routes.guarded(routes.steer), methods=["POST"]),
            Route("/files/{sid}/{path:path}", routes.guarded(routes.file)),
        ]
    )
    app.state.access = access
    return app


class _Routes:
    def __init__(self, hub: Sessions, port_of: Any, access: ViewAccess, overview: Any, files: Any, replay: Any) -> None:
        self.hub, self.port_of, self.access = hub, port_of, access
        self.overview, self.files, self.replay = overview, files, replay

    @property
    def url(self) -> str:
        return f"http://{LOOPBACK}:{self.port_of()}/"

    def guarded(self, endpoint: Any) -> Any:
        """`endpoint` behind the Host and Origin rules and a credential, its lookups and refusals answered
        as JSON errors; it is called with the request and its `Principal`."""

        async def answer(request: Request) -> Response:
            if refusal := self.refusal(request):
                return refusal
            cookie = request.cookies.get(self.access.cookie_name(self.port_of()))
            principal = await self.access.principal_of(cookie, request.headers.get("authorization"))
            if principal is None:
                message = LOGIN_NEEDED.format(url=self.url)
                if request.url.path == "/":
                    return HTMLResponse(f"<!doctype html><title>faea view</title><p>{message}</p>", 401)
                return JSONResponse({"error": message}, 401, headers={"www-authenticate": "Bearer"})
            try:
                return await endpoint(request, principal)
            except LookupError as exc:
                return JSONResponse({"error": str(exc)}, 404)
            except SteeringError as exc:
                return JSONResponse({"error": str(exc)}, exc.status)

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
        if any("\x00" in str(value) for value in request.path_params.values()):
            return JSONResponse({"error": "no such file in this view"}, 404)
        return None

    async def login(self, request: Request) -> Response:
        if refusal := self.refusal(request):
            return refusal
        principal = self.access.redeem(request.query_params.get("code", ""))
        if principal is None:
            message = (
                "this login link was used already, has expired, or is not this view's; make a new one with "
                f"`faea view-link {self.url}`"
            )
            return HTMLResponse(f"<!doctype html><title>faea view</title><p>{message}</p>", 403)
        answer = RedirectResponse("/", status_code=303)
        name = self.access.cookie_name(self.port_of())
        answer.set_cookie(name, self.access.new_cookie(principal), httponly=True, samesite="strict", path="/")
        return answer

    # --- sessions a principal may see ------------------------------------------------------------

    def visible(self, principal: Principal) -> list[SessionLive]:
        return [live for live in self.hub.sessions.values() if principal.may_see(live.owner)]

    def session_of(self, request: Request, principal: Principal, steering: bool = False) -> SessionLive:
        wanted = request.path_params["sid"]
        seen = self.visible(principal)
        if wanted != "current":
            found = self.hub.sessions.get(wanted)
            if found is None or not principal.may_see(found.owner):
                valid = ", ".join(live.id for live in seen) or "none yet"
                raise LookupError(f"no session {wanted[:40]!r}; sessions: {valid}")
            return found
        live = [s for s in seen if s.live]
        if steering and len(live) > 1:  # steer the one being watched, never a guess
            watched = [s for s in live if s.watchers]
            if len(watched) != 1:
                ids = ", ".join(s.id for s in live)
                raise SteeringError(f"{len(live)} sessions are live here: name one (--session ID; sessions: {ids})")
            return watched[0]
        chosen = live or seen
        if not chosen:
            raise LookupError("no session has made a tool call yet")
        return chosen[-1]

    # --- endpoints -------------------------------------------------------------------------------

    async def page(self, _: Request, __: Principal) -> Response:
        return Response(PAGE.read_text(), media_type="text/html; charset=utf-8", headers=NO_STORE)

    async def listing(self, _: Request, principal: Principal) -> Response:
        body: dict[str, Any] = {"sessions": [live.summary() for live in self.visible(principal)]}
        if self.overview is not None and principal.operator:
            body["batch"] = self.overview()
        return JSONResponse(body, headers=NO_STORE)

    async def new_link(self, request: Request, principal: Principal) -> Response:
        await _json_body(request)
        return JSONResponse({"link": self.access.link(self.url, principal)}, headers=NO_STORE)

    async def one(self, request: Request, principal: Principal) -> Response:
        return JSONResponse(self.session_of(request, principal).snapshot(), headers=NO_STORE)

    async def frame(self, request: Request, principal: Principal) -> Response:
        live = self.session_of(request, principal)
        if live.frame is None:
            raise LookupError("no frame yet: frames come once the session has reset and is watched")
        return Response(live.frame.image.data, media_type="image/png", headers=NO_STORE)

    async def replayed(self, request: Request, principal: Principal) -> Response:
        if self.replay is None:
            raise LookupError("a live session's frames are its own: replayed frames are for finished folders")
        query = request.query_params
        try:
            try_index, t = int(query["try"]), int(query["t"])
        except (KeyError, ValueError):
            raise SteeringError("give try=<try number>&t=<control step> (integers)") from None
        png, at = await self.replay(self.session_of(request, principal).id, try_index, t, query.get("camera"))
        return Response(png, media_type="image/png", headers={**NO_STORE, "x-faea-step": str(at)})

    async def events(self, request: Request, principal: Principal) -> Response:
        stream = _stream(self.session_of(request, principal))
        return StreamingResponse(stream, media_type="text/event-stream", headers=NO_STORE)

    async def steer(self, request: Request, principal: Principal) -> Response:
        live = self.session_of(request, principal, steering=True)
        _steer(live, request.path_params["action"], await _json_body(request))
        return JSONResponse({"ok": True, "session": live.id, "status": live.snapshot()["status"]})

    async def file(self, request: Request, principal: Principal) -> Response:
        sid = request.path_params["sid"]
        if not principal.operator:  # finished folders and batches are the operator's
            raise LookupError("no such file in this view")
        found = self.files(sid, request.path_params["path"]) if self.files else None
        if found is None:
            raise LookupError("no such file in this view")
        return FileResponse(found, headers=FILE_HEADERS)


ACTIONS = ("note", "pause", "resume", "end-try", "camera")


def _steer(live: SessionLive, action: str, body: dict[str, Any]) -> None:
    if live.session is None and action != "camera":
        raise SteeringError("this session has finished: it can be watched, not steered")
    if action == "note":
        live.note(body.get("text"))
    elif action == "pause":
        live.pause()
    elif action == "resume":
        live.resume()
    elif action == "end-try":
        live.end_try()
    elif action == "camera":
        live.set_camera(body.get("camera"))
    else:
        raise SteeringError(f"unknown action {action[:40]!r}; valid: {', '.join(ACTIONS)}")


async def _json_body(request: Request) -> dict[str, Any]:
    """The request's JSON object, read at most `MAX_BODY` bytes far (a longer body is refused while it comes)."""
    too_long = SteeringError(f"the body is over {MAX_BODY // 1024} KiB", status=413)
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > MAX_BODY:
        raise too_long
    raw = bytearray()
    async for chunk in request.stream():
        raw += chunk
        if len(raw) > MAX_BODY:
            raise too_long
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
