"""A session's simulator process, as the session sees it: started on demand (taking one of the server's
slots), called under the step timeout, lost on a crash or a hang (the slot freed at once), handed back
to its source (a fresh process, or a warm pool) when the session ends."""

from __future__ import annotations

from typing import Any, Protocol

from faea.contract.errors import FaeaError
from faea.server import protocol
from faea.server.worker.exits import WorkerCrashed, WorkerError, WorkerHung
from faea.server.worker.handle import Worker
from faea.server.worker.pool import COLD, WorkerSource


class SimulatorLost(FaeaError):
    """The simulator crashed or stopped answering: its process is gone, and the try with it."""


class SimulatorRefused(FaeaError):
    """The simulator refused a request or failed inside it (`protocol.Failed`): its process lives."""


class SlotKeeper(Protocol):
    """The server's simulator slots: one is held exactly while a session's simulator runs."""

    async def acquire(self, session: Any) -> None:
        """Take a slot, or raise `faea.server.session.errors.SessionError` saying what to do."""
        ...

    def release(self, session: Any) -> None: ...


class Simulator:
    """The simulator of `holder` (the session whose slot it takes); `slots` caps running simulators
    (None: no cap); `workers` gives it its process: a fresh one (the default) or a warm one."""

    def __init__(self, holder: Any, slots: SlotKeeper | None = None, workers: WorkerSource = COLD) -> None:
        self._holder = holder
        self._slots = slots
        self._workers = workers
        self.worker: Worker | None = None
        self.info: protocol.WorkerInfo | None = None  # of the last simulator that started
        self.crashes = 0

    @property
    def alive(self) -> bool:
        return self.worker is not None and self.worker.alive

    async def start(self, start: protocol.Start, timeout: float) -> None:
        """Start a simulator for `start` (a slot first: a refusal says what to do and holds nothing);
        `SimulatorRefused` when it cannot be built."""
        if self._slots is not None:
            await self._slots.acquire(self._holder)
        try:
            self.worker = await self._workers.acquire(start, timeout)
        except WorkerError as exc:
            self._gone()
            raise SimulatorRefused(str(exc)) from None
        except BaseException:
            self._gone()
            raise
        self.info = self.worker.info

    async def call(self, request: protocol.Request, timeout: float, on_progress: Any = None) -> Any:
        """One request to the simulator: `SimulatorLost` when its process died or hung (it is stopped and
        its slot free), `SimulatorRefused` when it answered with a failure."""
        worker = self.worker
        assert worker is not None, "no simulator is running"
        try:
            return await worker.call(request, timeout=timeout, on_progress=on_progress)
        except (WorkerCrashed, WorkerHung) as exc:
            self.crashes += 1
            self._gone()
            await self._workers.release(worker)  # already stopped: this only settles the account
            raise SimulatorLost(str(exc)) from None
        except WorkerError as exc:
            raise SimulatorRefused(str(exc)) from None

    def interrupt(self) -> None:
        """Ask a running request to stop at its next control step (`Worker.interrupt`)."""
        if self.worker is not None:
            self.worker.interrupt()

    async def stop(self) -> None:
        """Hand the simulator back to its source (a warm pool keeps it); its slot is free."""
        worker, self.worker = self.worker, None
        if worker is None:
            return
        try:
            await self._workers.release(worker)
        finally:
            self._gone()

    def _gone(self) -> None:
        """The simulator stopped (closed, crashed, never started): its slot is free."""
        self.worker = None
        if self._slots is not None:
            self._slots.release(self._holder)
