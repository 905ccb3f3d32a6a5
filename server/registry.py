"""Which `SimSession` a tool call belongs to, and when sessions end.

stdio serves exactly one session per process. Streamable HTTP serves one simulator per MCP
session, told apart by the ``mcp-session-id`` header of the handshake protocol; clients on the
stateless protocol can name their session with ``x-faea-session`` instead. Sessions idle longer
than the timeout are closed, and at most `max_sessions` live at once (each is a simulator
process, so this is a memory cap).
"""

from __future__ import annotations

import json
import secrets
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import anyio

from faea.server.session import ServerConfig, SessionError, SimSession

LOCAL_SESSION = "local"
SESSION_HEADERS = ("mcp-session-id", "x-faea-session")


def session_key(request: Any) -> str:
    """The session a request belongs to; `request` is the HTTP request, or None off HTTP."""
    if request is None:
        return LOCAL_SESSION
    for header in SESSION_HEADERS:
        value = request.headers.get(header)
        if value:
            return value
    raise SessionError(
        "this HTTP request carries no session: the server keeps one simulator per MCP session. "
        "Connect with the session handshake (protocol 2025-11-25) or send an x-faea-session header "
        "naming your session."
    )


class SessionRegistry:
    def __init__(self, config: ServerConfig, max_sessions: int, idle_timeout: float | None) -> None:
        self.config = config
        self.max_sessions = max_sessions
        self.idle_timeout = idle_timeout
        self._sessions: dict[str, SimSession] = {}
        self._lock = anyio.Lock()

    def _out_dir(self) -> Path:
        if self.config.session_dir is not None:
            return self.config.session_dir
        stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
        slug = self.config.task.replace("/", "_")
        return self.config.out_root / f"{self.config.benchmark}-{slug}-{stamp}-{secrets.token_hex(3)}"

    async def get(self, key: str) -> SimSession:
        async with self._lock:
            session = self._sessions.get(key)
            if session is None:
                if len(self._sessions) >= self.max_sessions:
                    raise SessionError(
                        f"the server already runs {self.max_sessions} simulator sessions (its --max-sessions); "
                        "close another session or wait for an idle one to time out"
                    )
                session = SimSession(self.config, key, self._out_dir())
                self._sessions[key] = session
            session.last_active = time.monotonic()
            return session

    async def reap_idle(self) -> list[str]:
        """Close sessions idle past the timeout; returns their keys."""
        if self.idle_timeout is None:
            return []
        now = time.monotonic()
        async with self._lock:
            idle = [
                k for k, s in self._sessions.items() if now - s.last_active > self.idle_timeout and not s.lock.locked()
            ]
            closing = [self._sessions.pop(k) for k in idle]
        for session in closing:
            await session.close()
        return idle

    async def reap_forever(self, interval: float) -> None:
        while True:
            await anyio.sleep(interval)
            await self.reap_idle()

    async def close_all(self) -> None:
        async with self._lock:
            sessions, self._sessions = list(self._sessions.values()), {}
        for session in sessions:
            with anyio.CancelScope(shield=True):
                await session.close()

    def __len__(self) -> int:
        return len(self._sessions)


def log_call(
    session: SimSession,
    tool: str,
    arguments: dict[str, Any],
    summary: str | None,
    duration_s: float,
    error: str | None,
) -> None:
    """Append one tool call to the session's log (one JSON object per line)."""
    line = {
        "time": datetime.now(timezone.utc).isoformat(timespec="milliseconds"),
        "session": session.id,
        "tool": tool,
        "arguments": arguments,
        "result": summary,
        "duration_ms": round(duration_s * 1000, 2),
        "error": error,
    }
    session.call_log.write(json.dumps(line) + "\n")
    session.call_log.flush()  # one line per call reaches the disk at once: a crash loses nothing
