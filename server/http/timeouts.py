"""Bounded requests on the HTTP transport: a request arrives whole in time, or its connection closes.

A request's headers and body must arrive within `REQUEST_TIMEOUT_S` of its first byte (for the first
request of a connection, of the connection's opening): `BoundedH11Protocol` is the h11 protocol
uvicorn runs, with that deadline added, answering 408 and closing. A client that sends half a request
and waits holds its connection that long, no longer. An event stream (a GET, whose request is whole
at once) runs as long as it likes; an idle kept-alive connection is closed by uvicorn's own
keep-alive timeout.
"""

from __future__ import annotations

import asyncio

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

REQUEST_TIMEOUT_S = 15.0


class BoundedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol, with a deadline for each request to arrive whole (`REQUEST_TIMEOUT_S`
    from its first byte, or from the connection's opening for the first request)."""

    request_timeout_s = REQUEST_TIMEOUT_S

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        self._request_timer: asyncio.TimerHandle | None = None
        super().connection_made(transport)
        self._arm()

    def data_received(self, data: bytes) -> None:
        if self._request_timer is None and self.conn.their_state is h11.IDLE:
            self._arm()  # the first byte of the next request on a kept-alive connection
        super().data_received(data)
        self._check()

    def handle_events(self) -> None:
        super().handle_events()
        self._check()

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)

    def _arm(self) -> None:
        self._disarm()
        self._request_timer = self.loop.call_later(self.request_timeout_s, self._expired)

    def _disarm(self) -> None:
        if self._request_timer is not None:
            self._request_timer.cancel()
            self._request_timer = None

    def _check(self) -> None:
        """The request is whole (or the connection is done with): no deadline any more."""
        if self._request_timer is not None and self._arrived():
            self._disarm()

    def _arrived(self) -> bool:
        return self.conn.their_state in (h11.DONE, h11.MUST_CLOSE, h11.CLOSED, h11.ERROR)

    def _expired(self) -> None:
        self._request_timer = None
        if self._arrived() or self.transport.is_closing():
            return
        if self.cycle is None or not self.cycle.response_started:
            body = b"the request did not arrive whole within %d s\n" % self.request_timeout_s
            head = b"HTTP/1.1 408 Request Timeout\r\ncontent-type: text/plain\r\nconnection: close\r\n"
            self.transport.write(head + b"content-length: %d\r\n\r\n" % len(body) + body)
        self.transport.close()
