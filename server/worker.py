"""One simulator in its own process, so a segfault or a hang costs a try, never the server.

The server holds a `Worker` (the handle); the child runs `_serve`, which owns the adapter and
answers one request at a time over a pipe. A whole `step` motion segment runs inside the child,
so a 20-step segment costs one round trip, not twenty.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import socket
import subprocess
import sys
import traceback
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

import anyio
import numpy as np


class WorkerError(RuntimeError):
    """Base class: the worker could not answer. `kind` names what happened."""

    kind = "error"


class WorkerCrashed(WorkerError):
    kind = "crashed"


class WorkerHung(WorkerError):
    kind = "hung"


class WorkerSimulatorError(WorkerError):
    """The simulator refused or diverged; the process is alive but the try is spoiled."""

    kind = "simulator"


@dataclass
class StepRequest:
    target: tuple[float, ...]
    gripper: float
    max_steps: int
    tolerance: float | None
    reach_radius: float
    record: tuple[str, int, int, int] | None = None  # camera, width, height, every n steps
    steps_before: int = 0  # control steps already run in this try (sets the recording phase)


@dataclass
class StepReply:
    steps: int
    distance: float
    reached: bool
    success: bool
    success_at: int | None  # 1-based control step within this call where success first held
    state: dict[str, Any]
    frames: list[np.ndarray] = field(default_factory=list)


# --- the child process -------------------------------------------------------------------------


def _serve(conn: Connection, benchmark: str, task: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when we stop
    from faea.adapters.base import SimulatorError
    from faea.adapters.registry import get_benchmark

    try:
        adapter = get_benchmark(benchmark).make(task)
    except Exception as exc:
        conn.send(("error", "start", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ok", {"action_spec": adapter.action_spec, "cameras": adapter.cameras, "task": adapter.task}))
    handlers = _handlers(adapter)
    while True:
        try:
            op, args = conn.recv()
        except EOFError:
            break
        if op == "close":
            break
        try:
            conn.send(("ok", handlers[op](*args)))
        except SimulatorError as exc:
            conn.send(("error", "simulator", str(exc)))
        except Exception as exc:
            detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            print(traceback.format_exc(), file=sys.stderr)
            conn.send(("error", "internal", detail))
    adapter.close()


def _handlers(adapter: Any) -> dict[str, Any]:
    from faea.adapters.base import Action, SimulatorError

    def checked_state() -> dict[str, Any]:
        state = adapter.state()
        for name, value in state.items():
            if not np.all(np.isfinite(np.asarray(value, dtype=np.float64))):
                raise SimulatorError(f"the simulation diverged: state field {name!r} is not finite")
        return state

    def reset(seed: int) -> dict[str, Any]:
        adapter.reset(seed)
        return checked_state()

    def step(request: StepRequest) -> StepReply:
        target = np.asarray(request.target[:3], dtype=np.float64)
        action = Action(
            position=(float(target[0]), float(target[1]), float(target[2])),
            gripper=request.gripper,
            orientation=tuple(request.target[3:]) or None,
        )
        frames: list[np.ndarray] = []
        success_at = None
        steps = 0
        tolerance = request.tolerance
        while steps < request.max_steps:
            info = adapter.apply(action)
            steps += 1
            if info.success and success_at is None:
                success_at = steps
            if request.record is not None and (request.steps_before + steps) % request.record[3] == 0:
                frames.append(adapter.render(*request.record[:3]))
            if tolerance is not None and float(np.linalg.norm(adapter.hand_position() - target)) <= tolerance:
                break
        distance = float(np.linalg.norm(adapter.hand_position() - target))
        if not np.isfinite(distance):
            raise SimulatorError("the simulation diverged: the end-effector position is not finite")
        return StepReply(
            steps=steps,
            distance=distance,
            reached=distance <= request.reach_radius,
            success=adapter.success(),
            success_at=success_at,
            state=checked_state(),
            frames=frames,
        )

    return {
        "reset": reset,
        "state": checked_state,
        "step": step,
        "success": lambda: bool(adapter.success()),
        "render": lambda camera, width, height: adapter.render(camera, width, height),
    }


# --- the handle in the server process ----------------------------------------------------------


def _describe_exit(code: int | None) -> str:
    if code is None:
        return "stopped answering"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


class Worker:
    """A handle on one simulator process, awaited from the server's event loop.

    The child is a fresh interpreter (``python -m faea.server.worker``), not a fork of a server
    that runs threads, and it never re-imports the caller's main module. Its stdout goes to our
    stderr: on stdio, our stdout is the MCP channel, which a printing simulator would corrupt.
    Replies are awaited with `anyio.wait_readable` on the socket, so a call costs no thread hop
    and a hang is just a timeout.
    """

    def __init__(self, benchmark: str, task: str) -> None:
        self.benchmark = benchmark
        self.task = task
        ours, theirs = socket.socketpair()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "faea.server.worker", "--fd", str(theirs.fileno()), benchmark, task],
            stdin=subprocess.DEVNULL,
            stdout=sys.stderr,
            pass_fds=[theirs.fileno()],
        )
        theirs.close()
        self._socket = ours
        self._conn = Connection(os.dup(ours.fileno()))
        self.info: dict[str, Any] = {}

    @classmethod
    async def start(cls, benchmark: str, task: str, timeout: float) -> Worker:
        worker = cls(benchmark, task)
        worker.info = await worker._receive(timeout, "starting the simulator")
        return worker

    @property
    def alive(self) -> bool:
        return self._process.poll() is None

    @property
    def pid(self) -> int:
        return self._process.pid

    async def call(self, op: str, *args: Any, timeout: float) -> Any:
        try:
            self._conn.send((op, args))
        except OSError:
            raise await self._crashed(f"during {op}") from None
        return await self._receive(timeout, op)

    async def _receive(self, timeout: float, what: str) -> Any:
        with anyio.move_on_after(timeout) as waited:
            await anyio.wait_readable(self._socket)
        if waited.cancelled_caught:
            self.kill()
            raise WorkerHung(f"the simulator did not answer within {timeout:g} s during {what} and was stopped")
        try:
            status, *payload = self._conn.recv()
        except (EOFError, OSError):
            raise await self._crashed(f"during {what}") from None
        if status == "ok":
            return payload[0]
        kind, message = payload
        if kind == "simulator":
            raise WorkerSimulatorError(message)
        if kind == "start":
            self.kill()
            raise WorkerCrashed(f"the simulator failed to start: {message}")
        raise WorkerError(f"the simulator raised {message}")

    async def _crashed(self, when: str) -> WorkerCrashed:
        code = None
        with anyio.move_on_after(5):
            while (code := self._process.poll()) is None:
                await anyio.sleep(0.02)
        self.kill()
        return WorkerCrashed(f"the simulator process {_describe_exit(code)} {when}")

    def kill(self) -> None:
        if self._process.poll() is None:
            self._process.kill()
        self._process.wait()
        self._conn.close()
        self._socket.close()

    async def close(self, timeout: float = 5.0) -> None:
        if self._process.poll() is None:
            with contextlib.suppress(OSError):
                self._conn.send(("close", ()))
            with anyio.move_on_after(timeout):
                while self._process.poll() is None:
                    await anyio.sleep(0.02)
        self.kill()


def main() -> None:
    parser = argparse.ArgumentParser(description="faea simulator worker (started by the server)")
    parser.add_argument("--fd", type=int, required=True)
    parser.add_argument("benchmark")
    parser.add_argument("task")
    args = parser.parse_args()
    _serve(Connection(args.fd), args.benchmark, args.task)


if __name__ == "__main__":
    # Run from the package module, not __main__, so pickled StepRequest/StepReply keep their names.
    from faea.server import worker

    worker.main()
