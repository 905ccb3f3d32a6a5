"""Fair shares and bounded requests on the HTTP transport (docs/security.md).

* **Shares.** A *client* is its bearer token's client id. No client holds more than `CLIENT_SHARE` of
  either session pool: the MCP handshake sessions (`ClientShares`, checked by `SessionGate` before the
  SDK opens one) and the stateless session tokens (`faea.server.session.registry.SessionRegistry.issue`); nor
  more than its share of the simulators (`faea.server.session.slots`). A client over its share gets 429 saying
  which limit it hit and what to do; a full pool gets 503 saying the same. Without tokens (loopback
  only) every local client is one client, whatever loopback address it connects from: there are no
  shares then, only the pools' sizes (give each client a token to keep them apart).

Requests that arrive too slowly are cut off by `faea.server.http.timeouts`.
"""

from __future__ import annotations

import contextvars
import json
import math
from typing import Any

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Receive, Scope, Send

from faea.server.mcp.identity import client_of
from faea.server.session.slots import CLIENT_SHARE, share_of

# The client of the request being served (set by `ShareGate`, read where the SDK admits a session).
current_client: contextvars.ContextVar[str | None] = contextvars.ContextVar("faea_client", default=None)


def client_key(scope: Scope) -> str | None:
    """Who a request counts against: its bearer client; None without tokens (every local client is one)."""
    client = client_of(scope.get("user"))
    return f"token:{client}" if client is not None else None


class ClientShares:
    """Live handshake sessions by client (what `ShareGate` counts)."""

    def __init__(self, pool: int) -> None:
        self.pool = pool
        self.share = share_of(pool)
        self._owner: dict[str, str] = {}  # session id -> client

    def admitted(self, session_id: str, client: str | None) -> None:
        if client is not None:
            self._owner[session_id] = client

    def discarded(self, session_id: str) -> None:
        self._owner.pop(session_id, None)

    def held_by(self, client: str) -> int:
        return sum(1 for owner in self._owner.values() if owner == client)

    def over_share(self, client: str) -> bool:
        return self.held_by(client) >= self.share


def refusal(status: int, message: str, retry_after_s: float | None) -> dict[str, Any]:
    """An HTTP refusal as (status, headers, body) parts for `send_refusal`."""
    headers = [(b"content-type", b"application/json")]
    if retry_after_s is not None:
        headers.append((b"retry-after", str(math.ceil(retry_after_s)).encode()))
    return {"status": status, "headers": headers, "body": json.dumps({"error": message}).encode()}


async def send_refusal(send: Send, refused: dict[str, Any]) -> None:
    await send({"type": "http.response.start", "status": refused["status"], "headers": refused["headers"]})
    await send({"type": "http.response.body", "body": refused["body"]})


class SessionGate:
    """In front of the SDK's session manager, for every ``/mcp`` request:

    * tags it with its client (`current_client`);
    * refuses one that would open a handshake session with 429 when its client holds its share, with
      503 when the pool is full, saying which limit and what to do;
    * answers one for a session the server ended (idle, detached, reclaimed) with the SDK's 404 and
      the reason, so its client knows why before it opens a new one.
    """

    def __init__(self, app: ASGIApp, manager: Any, registry: Any) -> None:
        self.app = app
        self.manager = manager  # `faea.server.http.transport.MintingSessionManager`
        self.registry = registry  # `faea.server.session.registry.SessionRegistry`

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        client = client_key(scope)
        token = current_client.set(client)
        try:
            session_id = Headers(scope=scope).get("mcp-session-id")
            refused = None
            if session_id is None and scope.get("method") == "POST":
                refused = self._opening_refused(client)
            elif session_id is not None and not self.manager.knows(session_id):
                why = self.registry.ended_reason(f"mcp:{session_id}")
                if why is not None:
                    refused = gone(f"Session not found: this session has ended ({why}). Open a new session.")
            if refused is not None:
                await send_refusal(send, refused)
                return
            await self.app(scope, receive, send)
        finally:
            current_client.reset(token)

    def _opening_refused(self, client: str | None) -> dict[str, Any] | None:
        shares, idle = self.manager.shares, self.registry.idle_timeout
        wait = f", or wait for idle ones to time out (--idle-timeout {idle:g} s)" if idle is not None else ""
        close = "end MCP sessions you no longer use (an MCP client's close sends DELETE /mcp)"
        if client is not None and shares.over_share(client):
            message = (
                f"this client already holds {shares.share} of this server's {shares.pool} MCP sessions, its share "
                f"(a client may hold {CLIENT_SHARE:.0%} of them, so that no client locks the others out); "
                f"{close}{wait}"
            )
            return refusal(429, message, idle)
        if self.manager.open_sessions >= shares.pool:
            return refusal(503, f"all {shares.pool} MCP sessions of this server are open; {close}{wait}", idle)
        return None


def gone(message: str) -> dict[str, Any]:
    """The SDK's 404 for an unknown session, with a reason (a JSON-RPC error, as the SDK sends it)."""
    body = {"jsonrpc": "2.0", "id": None, "error": {"code": -32600, "message": message}}
    return {"status": 404, "headers": [(b"content-type", b"application/json")], "body": json.dumps(body).encode()}
