"""How a simulator worker fails and ends: the errors its handle raises (`faea.server.worker.handle`), its
exit described in words, and waiting for a process that is not our child to exit."""

from __future__ import annotations

import os
import signal

import anyio


class WorkerError(RuntimeError):
    """The worker could not answer; subclasses say why."""


class WorkerCrashed(WorkerError):
    pass


class WorkerHung(WorkerError):
    pass


class WorkerSimulatorError(WorkerError):
    """The simulator refused or diverged; the process is alive but the try is spoiled."""


def describe_exit(code: int | None) -> str:
    if code is None:
        return "stopped answering"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


async def wait_for_exit(pid: int | None, timeout: float = 10.0) -> None:
    """Wait until a process that is not our child (the encoder of a dead worker) has exited."""
    if pid is None:
        return
    with anyio.move_on_after(timeout):
        while True:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return
            await anyio.sleep(0.05)
