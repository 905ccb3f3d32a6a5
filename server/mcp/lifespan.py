"""What runs beside the tools for the server's lifetime: the session registry, prewarm, signals, the live view."""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import anyio

from faea.server.session.registry import COLD, LOCAL_SESSION, SessionRegistry, WorkerSource
from faea.server.session.session import ServerConfig, SessionError

if TYPE_CHECKING:
    from faea.server.live.web import ViewServer


@dataclass(frozen=True)
class Lifespan:
    """What runs beside the tools for the server's lifetime.

    `prewarm` starts the stdio session's simulator at once. `exit_on_signal` (stdio) makes SIGINT
    and SIGTERM save everything (videos, meta.json) and stop the simulators before the process
    exits: the stdio transport's blocked stdin reader would otherwise ignore SIGINT, and SIGTERM
    would kill the process mid-recording. `registry`: the HTTP transport's, shared with its routes.
    `workers` gives the sessions of a registry made here their simulator processes
    (`faea.server.worker.pool`: fresh ones by default; a batch running the server in process passes its pool,
    and, with `live`, the hub its one live view shows every run's session on).
    """

    config: ServerConfig
    max_sessions: int = 1
    idle_timeout: float | None = None
    prewarm: bool = False
    exit_on_signal: bool = False
    registry: SessionRegistry | None = None
    workers: WorkerSource = COLD
    live: Any = None  # a `faea.server.live.hub.LiveHub` that another's view serves (a batch's), shared here

    @asynccontextmanager
    async def __call__(self, _: Any) -> AsyncIterator[SessionRegistry]:
        registry = self.registry
        if registry is None:
            registry = SessionRegistry(
                self.config, max_sessions=self.max_sessions, idle_timeout=self.idle_timeout, workers=self.workers
            )
        if self.live is not None:
            registry.live = self.live
        async with registry.running(), anyio.create_task_group() as tasks:
            view = _live_view(registry, self.config.view_port, tasks) if self.config.view_port is not None else None
            if self.prewarm:
                tasks.start_soon(_prewarm, registry)
            if self.exit_on_signal:
                tasks.start_soon(_exit_on_signal, registry, view)
            try:
                yield registry
            finally:
                if view is not None:
                    with anyio.CancelScope(shield=True):
                        await view.stop()
                tasks.cancel_scope.cancel()


def _live_view(registry: SessionRegistry, port: int, tasks: Any) -> ViewServer:
    """The live view (`faea.server.live`) of this server's sessions, on a loopback port."""
    from faea.server.live.hub import LiveHub
    from faea.server.live.web import ViewServer, bind, view_app

    listener = bind(port)
    hub = registry.live = registry.live or LiveHub()
    app = view_app(hub, lambda: listener.getsockname()[1], verifier=registry.verifier)
    view = ViewServer(app, listener, [hub])
    hub.url = view.url
    tasks.start_soon(view.serve)
    tasks.start_soon(hub.refresh_forever)
    return view


async def _prewarm(registry: SessionRegistry) -> None:
    session = await registry.get(LOCAL_SESSION)
    # A failure here is reported to the model by its first reset, which tries again.
    async with session.lock:
        with contextlib.suppress(SessionError):
            await session.start_worker()


async def _exit_on_signal(registry: SessionRegistry, view: ViewServer | None) -> None:
    with anyio.open_signal_receiver(signal.SIGINT, signal.SIGTERM) as signals:
        async for received in signals:
            await registry.close_all()
            if view is not None:
                await view.stop(timeout=1.0)
            os._exit(128 + received)
