"""What runs beside the tools for the server's lifetime: the session registry, prewarm, signals."""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import Any

import anyio

from faea.server.pool import COLD, WorkerSource
from faea.server.session import ServerConfig, SessionError
from faea.server.sessions import LOCAL_SESSION, SessionRegistry


@dataclass(frozen=True)
class Lifespan:
    """What runs beside the tools for the server's lifetime.

    `prewarm` starts the stdio session's simulator at once. `exit_on_signal` (stdio) makes SIGINT
    and SIGTERM save everything (videos, meta.json) and stop the simulators before the process
    exits: the stdio transport's blocked stdin reader would otherwise ignore SIGINT, and SIGTERM
    would kill the process mid-recording. `registry`: the HTTP transport's, shared with its routes.
    `workers` gives the sessions of a registry made here their simulator processes
    (`faea.server.pool`: fresh ones by default; a batch running the server in process passes its pool).
    """

    config: ServerConfig
    max_sessions: int = 1
    idle_timeout: float | None = None
    prewarm: bool = False
    exit_on_signal: bool = False
    registry: SessionRegistry | None = None
    workers: WorkerSource = COLD

    @asynccontextmanager
    async def __call__(self, _: Any) -> AsyncIterator[SessionRegistry]:
        registry = self.registry
        if registry is None:
            registry = SessionRegistry(
                self.config, max_sessions=self.max_sessions, idle_timeout=self.idle_timeout, workers=self.workers
            )
        async with registry.running(), anyio.create_task_group() as tasks:
            if self.prewarm:
                tasks.start_soon(_prewarm, registry)
            if self.exit_on_signal:
                tasks.start_soon(_exit_on_signal, registry)
            try:
                yield registry
            finally:
                tasks.cancel_scope.cancel()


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
