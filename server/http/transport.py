"""How `faea serve` is reached: stdio for one local agent, streamable HTTP for remote ones.

The HTTP app is the SDK's pieces put together with faea's rules (docs/security.md):

* ``/mcp``: the SDK's streamable-HTTP session manager, with handshake session ids of 256 random
  bits (`MintingSessionManager`; the SDK's own are uuid4, 122 bits), the Host/Origin allow-list on
  every request, and, with tokens, the SDK's bearer auth (`BearerAuthBackend`,
  `RequireAuthMiddleware`); `StreamWatch` tells the registry when a client's event stream closes;
* ``/mcp/sessions``: ``POST`` issues a stateless client its session token, ``DELETE`` (with the
  token in ``x-faea-session``) ends that session; same auth and allow-list.

The socket is listening before the banner is printed, so ``--port 0`` prints the port the system
chose, and a client that read the banner can connect at once.
"""

from __future__ import annotations

import argparse
import math
import secrets
import socket
import sys
from typing import Any

from mcp.server.auth.middleware.auth_context import AuthContextMiddleware
from mcp.server.auth.middleware.bearer_auth import BearerAuthBackend, RequireAuthMiddleware
from mcp.server.streamable_http import StreamableHTTPServerTransport
from mcp.server.streamable_http_manager import StreamableHTTPASGIApp, StreamableHTTPSessionManager
from mcp.server.transport_security import TransportSecurityMiddleware
from starlette.applications import Starlette
from starlette.datastructures import Headers
from starlette.middleware import Middleware
from starlette.middleware.authentication import AuthenticationMiddleware
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.types import ASGIApp, Receive, Scope, Send

from faea.server.http.auth import HttpSecurity, redact_logs
from faea.server.http.limits import ClientShares, SessionGate, client_key, current_client
from faea.server.mcp.arguments import StrictServer
from faea.server.mcp.identity import client_of
from faea.server.mcp.server import build_server
from faea.server.session.registry import SESSION_HEADER, SESSIONS_PATH, PoolExhausted, SessionRegistry
from faea.server.session.session import ServerConfig
from faea.server.session.slots import default_client_slots

MCP_PATH = "/mcp"
SESSION_ID_BYTES = 32  # 256 random bits per handshake session id
SDK_IDLE_MARGIN_S = 60.0
HANDSHAKE_SESSIONS_PER_SLOT = 16  # SDK sessions without a simulator are cheap (and end when detached)


def new_session_id() -> str:
    return secrets.token_urlsafe(SESSION_ID_BYTES)


class MintingSessionManager(StreamableHTTPSessionManager):
    """The SDK's session manager, minting session ids from `secrets` (256 bits, not uuid4's 122), and
    keeping each client to its share of the sessions (`faea.server.http.limits`).

    `_admit_session` mirrors mcp 2.3's own, but for the id and the share; everything else (checking
    the id on every request, binding it to the bearer client, DELETE, the idle timeout) is the SDK's.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.shares = ClientShares(self.max_sessions or 0)

    @property
    def open_sessions(self) -> int:
        return len(self._server_instances)

    def knows(self, session_id: str) -> bool:
        return session_id in self._server_instances

    def _admit_session(self, requestor: Any) -> StreamableHTTPServerTransport | None:
        if self.max_sessions is not None and len(self._server_instances) >= self.max_sessions:
            return None
        client = current_client.get()
        if client is not None and self.shares.over_share(client):  # two openings raced past the gate
            return None
        session_id = new_session_id()
        transport = StreamableHTTPServerTransport(
            mcp_session_id=session_id,
            is_json_response_enabled=self.json_response,
            event_store=self.event_store,
            security_settings=self.security_settings,
            retry_interval=self.retry_interval,
            idle_timeout=self.session_idle_timeout,
        )
        if requestor is not None:
            self._session_owners[session_id] = requestor
        self._server_instances[session_id] = transport
        self.shares.admitted(session_id, client)
        return transport

    async def _discard_session(self, session_id: str, transport: StreamableHTTPServerTransport) -> None:
        self.shares.discarded(session_id)
        await super()._discard_session(session_id, transport)

    async def close_session(self, session_id: str) -> None:
        """End a session from the server's side (idle, detached): its id answers 404 from now on."""
        transport = self._server_instances.get(session_id)
        if transport is not None:
            await self._discard_session(session_id, transport)


def _check_sdk() -> None:
    """Fail at start-up, not silently, if the SDK internals faea builds on have moved."""
    for method in ("_admit_session", "_discard_session"):
        if not callable(vars(StreamableHTTPSessionManager).get(method)):
            raise RuntimeError(f"this mcp SDK has no StreamableHTTPSessionManager.{method}; faea needs mcp 2.3")


class StreamWatch:
    """Tells the registry when a handshake session's event stream (its GET) opens and closes."""

    def __init__(self, app: ASGIApp, registry: SessionRegistry) -> None:
        self.app = app
        self.registry = registry

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        session_id = Headers(scope=scope).get("mcp-session-id") if scope.get("method") == "GET" else None
        if not session_id:
            await self.app(scope, receive, send)
            return
        opened = False

        async def watched(message: Any) -> None:
            nonlocal opened
            if message["type"] == "http.response.start" and message["status"] == 200:
                opened = True  # only the SDK opens a stream, and only for a session it knows
                self.registry.stream_opened(session_id)
            await send(message)

        try:
            await self.app(scope, receive, watched)
        finally:
            if opened:
                self.registry.stream_closed(session_id)


class SessionsEndpoint:
    """``/mcp/sessions``: POST issues a stateless session token, DELETE (token in the header) ends it."""

    def __init__(self, registry: SessionRegistry, security: HttpSecurity) -> None:
        self.registry = registry
        self.checks = TransportSecurityMiddleware(security.transport)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        request = Request(scope, receive)
        response = await self.checks.validate_request(request, is_post=False) or await self.answer(request)
        await response(scope, receive, send)

    async def answer(self, request: Request) -> Response:
        owner = client_of(request.scope.get("user"))
        if request.method == "POST":
            try:
                token = self.registry.issue(owner, client_key(request.scope))
            except PoolExhausted as exc:
                headers = {} if exc.retry_after_s is None else {"retry-after": str(math.ceil(exc.retry_after_s))}
                return JSONResponse({"error": str(exc)}, status_code=exc.status, headers=headers)
            body = {"session": token, "header": SESSION_HEADER, "idle_timeout_s": self.registry.idle_timeout}
            return JSONResponse(body, status_code=201, headers={"cache-control": "no-store"})
        if request.method == "DELETE":
            ended = await self.registry.revoke(request.headers.get(SESSION_HEADER), owner)
            return Response(status_code=204) if ended else JSONResponse({"error": "no such session"}, 404)
        return Response(status_code=405, headers={"allow": "POST, DELETE"})


def http_app(app: StrictServer, registry: SessionRegistry, security: HttpSecurity) -> Starlette:
    """The Starlette app serving `app` over streamable HTTP under `security`'s rules."""
    _check_sdk()
    manager = MintingSessionManager(
        app=app._lowlevel_server,  # what MCPServer.streamable_http_app hands the SDK's manager
        security_settings=security.transport,
        # Later than the registry's own idle end, which remembers why (the SDK's would not): a session
        # with no tool call at all is still ended, by the SDK, a minute after that.
        session_idle_timeout=None if registry.idle_timeout is None else registry.idle_timeout + SDK_IDLE_MARGIN_S,
        max_sessions=max(256, HANDSHAKE_SESSIONS_PER_SLOT * registry.max_sessions),
    )
    registry.close_transport = manager.close_session
    watched = StreamWatch(StreamableHTTPASGIApp(manager), registry)
    mcp: ASGIApp = SessionGate(watched, manager, registry)
    sessions: ASGIApp = SessionsEndpoint(registry, security)
    middleware: list[Middleware] = []
    verifier = security.verifier()
    if verifier is not None:
        middleware = [
            Middleware(AuthenticationMiddleware, backend=BearerAuthBackend(verifier)),
            Middleware(AuthContextMiddleware),
        ]
        mcp = RequireAuthMiddleware(mcp, required_scopes=[])
        sessions = RequireAuthMiddleware(sessions, required_scopes=[])
    elsewhere: ASGIApp = Response("Not Found", status_code=404)
    if verifier is not None:
        elsewhere = RequireAuthMiddleware(elsewhere, required_scopes=[])  # no path answers without the token
    routes = [Route(MCP_PATH, endpoint=mcp), Route(SESSIONS_PATH, endpoint=sessions), Mount("/", app=elsewhere)]
    return Starlette(routes=routes, middleware=middleware, lifespan=lambda _: manager.run())


def serve_stdio(config: ServerConfig) -> None:
    build_server(config, max_sessions=1, prewarm=True, exit_on_signal=True).run("stdio")


def serve_http(config: ServerConfig, args: argparse.Namespace, security: HttpSecurity) -> None:
    import anyio
    import uvicorn

    from faea.server.http.timeouts import BoundedH11Protocol

    client_slots = args.max_client_slots
    if client_slots is None:
        client_slots = default_client_slots(args.max_sessions, tokens=bool(security.tokens))
    registry = SessionRegistry(
        config, max_sessions=args.max_sessions, idle_timeout=args.idle_timeout, client_slots=client_slots
    )
    registry.verifier = security.verifier()  # the live view's: each token sees its own sessions
    app = build_server(config, registry=registry)
    starlette_app = http_app(app, registry, security)
    family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
    listener = socket.socket(family, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    listener.bind((args.host.strip("[]"), args.port))
    listener.listen(128)  # connections queue from here on: a client that read the banner can connect
    bound_port = listener.getsockname()[1]
    shown = f"[{args.host.strip('[]')}]" if family == socket.AF_INET6 else args.host
    where = f"http://{shown}:{bound_port}{MCP_PATH}"
    auth = "bearer token required" if security.tokens else "no token (loopback only)"
    print(f"faea: serving {config.benchmark}/{config.task} on {where} ({auth})", file=sys.stderr)
    if security.exposed:
        print(security.warning(f"{shown}:{bound_port}"), file=sys.stderr)
    protocol = type("Bounded", (BoundedH11Protocol,), {"request_timeout_s": args.request_timeout})
    config = uvicorn.Config(starlette_app, log_level="warning", server_header=False, http=protocol)
    server = uvicorn.Server(config)
    redact_logs("uvicorn", "uvicorn.error", "mcp")
    anyio.run(lambda: server.serve(sockets=[listener]))
