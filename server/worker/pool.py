"""Where sessions and replays get their simulator worker: a fresh process each, or a warm pool.

`ColdWorkers` (the default, what `faea serve` and `faea replay` use) starts a new worker process for
every session and stops it after. `WorkerPool` keeps worker processes alive between sessions, so a
batch pays process start-up and the simulator's imports once per worker, not once per session and
again for its replay: a session hands its worker back when it ends, and the next session (or the
replay of the episode just recorded) gets it with a new `Start`. The child then resets the simulator
it holds when that is proven to be as good as a new one (`Adapter.clean_reset`, same task, nothing
failed in it) and otherwise builds a new one in the same process (`faea.server.child.simulation`).

A worker that crashed, hung, or was cut off mid-call is never handed on: it is stopped. A pool never
holds more than `size` processes, idle and in use together (a LIBERO worker is 1.5-2 GB); a worker
of another benchmark is stopped rather than made to import a second simulator. A process that has
built `MAX_BUILDS` simulators is retired too: one that builds scene after scene grows (a LIBERO
worker: 1.6 GB after its first scene, about 2.1 GB after a few more), and a fresh one costs a
second or two every few dozen runs.
"""

from __future__ import annotations

from typing import Any, Protocol

import anyio

from faea.server import protocol
from faea.server.worker.handle import Worker

MAX_BUILDS = 24


class WorkerSource(Protocol):
    async def acquire(self, start: protocol.Start, timeout: float) -> Worker:
        """A worker whose simulator is built for `start`; `timeout` bounds the build (seconds)."""

    async def release(self, worker: Worker) -> None:
        """Take a worker back (dead or alive) once its session or replay is done with it."""


class ColdWorkers:
    """A fresh process for every session or replay, stopped when it is released."""

    async def acquire(self, start: protocol.Start, timeout: float) -> Worker:
        return await Worker.start(start, timeout)

    async def release(self, worker: Worker) -> None:
        await worker.close()


COLD = ColdWorkers()


class WorkerPool:
    """Up to `size` warm worker processes, handed from one session to the next."""

    def __init__(self, size: int, log: Any = None) -> None:
        self.size = max(1, size)
        self.log = log  # where its workers' output goes (default: our stderr)
        self._idle: list[Worker] = []  # least recently used first
        self._in_use = 0
        self._lock = anyio.Lock()
        self._closed = False
        self.workers: list[Worker] = []  # every process this pool started (for its accounting)
        self.handoffs = 0  # Starts on a warm process
        self.reused = 0  # of those, the simulator was reset rather than rebuilt

    async def acquire(self, start: protocol.Start, timeout: float) -> Worker:
        async with self._lock:
            warm = self._take(start)
            evicted = None
            if warm is None and self._idle and len(self._idle) + self._in_use >= self.size:
                evicted = self._idle.pop(0)  # make room: the least recently used
            self._in_use += 1
        try:
            if evicted is not None:
                await evicted.close()
            if warm is not None:
                info = await warm.restart(start, timeout)
                self.handoffs += 1
                self.reused += info.reused
                return warm
            worker = Worker(self.log)
            self.workers.append(worker)
            await worker.restart(start, timeout)
            return worker
        except BaseException:
            async with self._lock:
                self._in_use -= 1
            raise

    def _take(self, start: protocol.Start) -> Worker | None:
        """An idle worker of the same task if there is one, else of the same benchmark."""
        for same_task in (True, False):
            for worker in reversed(self._idle):
                began = worker.started_with
                if began is None or began.benchmark != start.benchmark:
                    continue
                if same_task and began.task != start.task:
                    continue
                self._idle.remove(worker)
                return worker
        return None

    async def release(self, worker: Worker) -> None:
        async with self._lock:
            self._in_use -= 1
            fresh = worker.info is not None and worker.info.builds < MAX_BUILDS
            keep = not self._closed and worker.reusable and fresh and len(self._idle) + self._in_use < self.size
            if keep:
                self._idle.append(worker)
        if keep:
            return
        if worker.reusable:
            await worker.close()
        else:  # dead, or cut off mid-call and busy with a request nobody awaits: no polite Close
            worker.kill()

    async def close(self) -> None:
        """Stop the idle workers; workers still in use are stopped when they are released."""
        async with self._lock:
            self._closed = True
            idle, self._idle = self._idle, []
        with anyio.CancelScope(shield=True):
            for worker in idle:
                await worker.close()

    @property
    def seconds(self) -> dict[str, float]:
        """Round-trip time by request type over every worker of this pool (simulator time)."""
        total: dict[str, float] = {}
        for worker in self.workers:
            for kind, value in worker.seconds.items():
                total[kind] = total.get(kind, 0.0) + value
        return total

    @property
    def idle_pids(self) -> list[int]:
        return [worker.pid for worker in self._idle if worker.alive]
