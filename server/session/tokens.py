"""The stateless protocol's sessions (MCP 2026-07-28, no handshake): a client asks for a session token
(``POST /mcp/sessions``) and sends it as ``x-faea-session`` with every request (docs/security.md).

A token has 256 random bits and is bound to the bearer client it was issued to; one this server did not
issue, or issued to another bearer client, names no session. A client holds at most its share of the
`MAX_TOKENS` (`faea.server.session.slots.share_of`); unused tokens expire after the idle timeout.
"""

from __future__ import annotations

import secrets
import time
from collections.abc import Mapping
from dataclasses import dataclass

from faea.server.session.errors import SessionError
from faea.server.session.slots import CLIENT_SHARE, share_of

SESSION_HEADER = "x-faea-session"
SESSIONS_PATH = "/mcp/sessions"
MAX_TOKENS = 1024  # issued stateless session tokens alive at once

NO_SESSION = (
    "this HTTP request belongs to no session, and the server keeps one simulator per session. Connect with "
    "the session handshake (protocol 2025-11-25, what MCP clients do by default), or, on the stateless "
    f"protocol, get a session token with POST {SESSIONS_PATH} and send it in an {SESSION_HEADER} header "
    "with every request (docs/security.md)."
)
UNKNOWN_TOKEN = (
    f"this {SESSION_HEADER} token is not a live session of this server (never issued, expired, ended, or "
    f"issued to another bearer token); get a new one with POST {SESSIONS_PATH} (docs/security.md)."
)


def token_key(token: str) -> str:
    """The registry's key of a token's session."""
    return f"token:{token}"


class PoolExhausted(SessionError):
    """No session token for this request: `status` 429 (the client's share is used) or 503 (all are)."""

    def __init__(self, message: str, status: int, retry_after_s: float | None) -> None:
        super().__init__(message)
        self.status = status
        self.retry_after_s = retry_after_s


@dataclass
class _Token:
    owner: str | None  # the bearer client it was issued to
    last_used: float
    client: str | None = None  # whose share it counts against (`faea.server.http.limits.client_key`)


class SessionTokens:
    """The tokens issued and alive."""

    def __init__(self, idle_timeout: float | None) -> None:
        self.idle_timeout = idle_timeout
        self._tokens: dict[str, _Token] = {}

    def issue(self, owner: str | None, client: str | None = None) -> str:
        """A new session token (256 random bits) bound to the bearer client `owner`; `client` may hold at
        most its share of the `MAX_TOKENS`."""
        share = share_of(MAX_TOKENS)
        end = f"end unused ones with DELETE {SESSIONS_PATH} (their {SESSION_HEADER} header)"
        wait = f" or wait for them to expire (--idle-timeout {self.idle_timeout:g} s)" if self.idle_timeout else ""
        if client is not None and sum(1 for t in self._tokens.values() if t.client == client) >= share:
            raise PoolExhausted(
                f"this client already holds {share} of this server's {MAX_TOKENS} session tokens, its share (a "
                f"client may hold {CLIENT_SHARE:.0%} of them, so that no client locks the others out); {end}{wait}",
                429,
                self.idle_timeout,
            )
        if len(self._tokens) >= MAX_TOKENS:
            raise PoolExhausted(
                f"this server already has all {MAX_TOKENS} session tokens out; {end}{wait}", 503, self.idle_timeout
            )
        token = secrets.token_urlsafe(32)
        self._tokens[token] = _Token(owner, time.monotonic(), client)
        return token

    def resolve(self, token: str | None, owner: str | None, ended: Mapping[str, str]) -> str:
        """The session key of a request's token; refused (saying why, from `ended` if it ended) unless this
        server issued it to `owner`."""
        if not token:
            raise SessionError(NO_SESSION)
        entry = self._tokens.get(token)
        if entry is None or entry.owner != owner:
            why = ended.get(token_key(token)) if entry is None else None
            raise SessionError(f"this session has ended: {why}. Open a new session." if why else UNKNOWN_TOKEN)
        entry.last_used = time.monotonic()
        return token_key(token)

    def owned_by(self, token: str, owner: str | None) -> bool:
        entry = self._tokens.get(token)
        return entry is not None and entry.owner == owner

    def forget(self, token: str) -> None:
        self._tokens.pop(token, None)

    def expire(self, unused_since: float, in_use: set[str]) -> None:
        """Drop the tokens not used since `unused_since` whose session never started (keys not `in_use`)."""
        for token in [t for t, e in self._tokens.items() if e.last_used < unused_since]:
            if token_key(token) not in in_use:
                del self._tokens[token]
