"""Which `SimSession` a tool call belongs to, when sessions end, and the server's lifespan.

stdio serves exactly one session per process. Streamable HTTP serves one simulator per MCP
session, told apart by the ``mcp-session-id`` header of the handshake protocol; clients on the
stateless protocol can name their session with ``x-faea-session`` instead. Sessions idle longer
than the timeout are closed, and at most `max_sessions` live at once (each is a simulator
process, so this is a memory cap). This registry is the only cap and the only idle timer: the
SDK's session manager is left unlimited.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import signal
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import anyio

from faea.server.pool import COLD, WorkerSource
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
    def __init__(
        self, config: ServerConfig, max_sessions: int, idle_timeout: float | None, workers: WorkerSource = COLD
    ) -> None:
        self.config = config
        self.workers = workers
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
                session = SimSession(self.config, key, self._out_dir(), self.workers)
                self._sessions[key] = session
            session.last_active = time.monotonic()
            return session

    async def reap_idle(self) -> list[str]:
        """Close sessions idle past the timeout (never one that is running a call); returns their keys."""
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


@dataclass(frozen=True)
class Lifespan:
    """What runs beside the tools for the server's lifetime.

    `prewarm` starts the stdio session's simulator at once. `exit_on_signal` (stdio) makes SIGINT
    and SIGTERM save everything (videos, meta.json) and stop the simulators before the process
    exits: the stdio transport's blocked stdin reader would otherwise ignore SIGINT, and SIGTERM
    would kill the process mid-recording. `workers` gives sessions their simulator processes
    (`faea.server.pool`: fresh ones by default; a batch running the server in process passes its pool).
    """

    config: ServerConfig
    max_sessions: int = 1
    idle_timeout: float | None = None
    prewarm: bool = False
    exit_on_signal: bool = False
    workers: WorkerSource = COLD

    @asynccontextmanager
    async def __call__(self, _: Any) -> AsyncIterator[SessionRegistry]:
        registry = SessionRegistry(
            self.config, max_sessions=self.max_sessions, idle_timeout=self.idle_timeout, workers=self.workers
        )
        async with anyio.create_task_group() as tasks:
            if self.prewarm:
                tasks.start_soon(_prewarm, registry)
            if self.exit_on_signal:
                tasks.start_soon(_exit_on_signal, registry)
            if self.idle_timeout is not None:
                tasks.start_soon(registry.reap_forever, min(self.idle_timeout / 4, 30.0))
            try:
                yield registry
            finally:
                tasks.cancel_scope.cancel()
                # Shielded: inside the cancelled task group, close_all's first await would be cancelled
                # and leave every session (its worker, its recording, its meta.json) unclosed.
                with anyio.CancelScope(shield=True):
                    await registry.close_all()


async def _prewarm(registry: SessionRegistry) -> None:
    session = await registry.get(LOCAL_SESSION)
    # A failure here is reported to the model by its first reset, which tries again.
    async with session.lock:
        with contextlib.suppress(SessionError):
            await session.start_worker()


async def _exit_on_signal(registry: SessionRegistry) -> None:
    with anyio.open_signal_receiver(signal.SIGINT, signal.SIGTERM) as signals:
        async for received in signals:
            await registry.close_all()
            os._exit(128 + received)
