"""Where a live view listens, and the bounds it keeps so that the MCP server beside it keeps working.

The view's uvicorn runs `ViewProtocol`: a request must arrive whole within `REQUEST_TIMEOUT_S` of its
first byte (`faea.server.http.timeouts`, as on ``/mcp``), and at most `MAX_VIEW_CONNECTIONS` are open at
once; a further one is answered 503 and closed at once. A view shares its process's file descriptors
with the MCP server and its simulators: however many connections a client opens and leaves half
sent, the view holds at most that many descriptors, for at most that long.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import sys
from collections.abc import Iterator
from typing import Any

import anyio
from starlette.applications import Starlette

from faea.server.http.timeouts import BoundedH11Protocol

LOOPBACK = "127.0.0.1"
MAX_VIEW_CONNECTIONS = 32  # a browser opens about 6 a page; scripts and `faea note` one each
REQUEST_TIMEOUT_S = 10.0
_BUSY_BODY = b"the live view has too many open connections; close some pages and try again\n"
_BUSY = (
    b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: text/plain\r\nconnection: close\r\n"
    + b"content-length: %d\r\n\r\n" % len(_BUSY_BODY)
    + _BUSY_BODY
)


class ViewProtocol(BoundedH11Protocol):
    """uvicorn's h11 protocol with the request deadline and a cap on open connections (`open` counts them,
    per subclass: each view makes its own in `_serve`)."""

    request_timeout_s = REQUEST_TIMEOUT_S
    max_connections = MAX_VIEW_CONNECTIONS
    open = 0

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        cls = type(self)
        self._counted = cls.open < cls.max_connections
        if not self._counted:
            transport.write(_BUSY)
            transport.close()
            return
        cls.open += 1
        super().connection_made(transport)

    def data_received(self, data: bytes) -> None:
        if self._counted:
            super().data_received(data)

    def eof_received(self) -> None:
        if self._counted:
            super().eof_received()

    def connection_lost(self, exc: Exception | None) -> None:
        if not self._counted:
            return
        self._counted = False
        type(self).open -= 1
        super().connection_lost(exc)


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
    """The page's server on `listener`: `serve` publishes the view's key for this user's other processes
    (`faea.server.live.access`), prints its ``view: <login link>`` line on stderr and serves until `stop`
    (which ends the open event streams, then the server, within a second or two)."""

    def __init__(self, app: Starlette, listener: socket.socket, hubs: list[Any]) -> None:
        self.app, self.listener, self.hubs = app, listener, hubs
        self.access = app.state.access  # `faea.server.live.access.ViewAccess`
        self._server: Any = None
        self._done = anyio.Event()

    @property
    def url(self) -> str:
        host, port = self.listener.getsockname()[:2]
        return f"http://{host}:{port}/"

    def login_link(self) -> str:
        return self.access.link(self.url)

    async def serve(self, announce: bool = True) -> None:
        self.access.publish(self.url)
        if announce:
            print(f"view: {self.login_link()}", file=sys.stderr, flush=True)
        try:
            await _serve(self, self.app, self.listener)
        finally:
            self.access.withdraw()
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

    protocol = type("ViewConnections", (ViewProtocol,), {"open": 0})
    config = uvicorn.Config(app, log_level="warning", server_header=False, lifespan="off", http=protocol)
    owner._server = Server(config)
    await owner._server.serve(sockets=[listener])
