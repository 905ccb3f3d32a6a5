"""Where a batch's runs execute: here (`LocalEngine`, the default) or on a Ray cluster (`RayEngine`).

An engine is entered once per batch (``async with``); `run(request, folder)` then carries out one
run into its task folder and returns its meta (what `faea.launcher.run.run_task` returns), and
`capacity` is how many runs the batch keeps in flight. Everything else, the task selection, resume,
Ctrl-C, the results layout and the summary, is `faea.launcher.batch`'s and the same for every engine.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

from faea.launcher.run import RunRequest, run_task
from faea.server.worker.pool import WorkerPool


class Engine(Protocol):
    name: str
    capacity: int  # runs in flight at once; known once the engine is entered

    async def __aenter__(self) -> Engine: ...

    async def __aexit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...

    async def run(self, request: RunRequest, folder: Path) -> dict[str, Any]:
        """One run into `folder` (empty or new); its meta, or an exception the batch records."""


class LocalEngine:
    """Runs in this process family, `parallel` at a time, on warm simulator workers.

    One `WorkerPool` of `parallel` processes serves every run of the batch: a run's session and its
    replay take a warm worker instead of starting (and importing) a simulator twice, and the scripted
    agent's server runs in this process instead of as a `faea serve` subprocess. `warm=False` keeps
    the cold path (fresh processes for everything, as `faea run` does). A custom `runner` (a
    `run_task` look-alike) is called as ``runner(request, folder, on_notice=...)``.
    """

    name = "local"

    def __init__(self, parallel: int, warm: bool = True, runner: Callable[..., Any] | None = None) -> None:
        self.capacity = max(1, parallel)
        self.warm = warm and runner is None
        self.runner = runner
        self.pool: WorkerPool | None = None
        self.live: Any = None  # the batch's live-view hub (`faea batch --view`): in-process runs show on it

    async def __aenter__(self) -> LocalEngine:
        if self.warm:
            self.pool = WorkerPool(self.capacity)
        return self

    async def __aexit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self.pool is not None:
            await self.pool.close()

    async def run(self, request: RunRequest, folder: Path) -> dict[str, Any]:
        if self.runner is not None:
            return await self.runner(request, folder, on_notice=lambda _: None)
        return await run_task(request, folder, on_notice=lambda _: None, workers=self.pool, live=self.live)
