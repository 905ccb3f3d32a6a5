"""One simulator in its own process, so a segfault or a hang costs a try, never the server.

The server holds a `Worker` (the handle); the child runs `serve`, which owns the adapter and
answers one request at a time (`faea.server.protocol` documents the exchange). A whole `step`
call, every segment of it, runs inside the child, so it costs one round trip however many
control steps it holds. Replies are read asynchronously with the step timeout covering the whole
reply: a child that stalls halfway through a message costs its own session a timeout and never
blocks the event loop that serves the other sessions.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import traceback
from typing import Any

import anyio

from faea.server import protocol
from faea.server.protocol import Failed, Ok

# A child reads and writes whole frames; the handle's side is non-blocking.
_CHUNK = 1 << 20


class WorkerError(RuntimeError):
    """The worker could not answer; subclasses say why."""


class WorkerCrashed(WorkerError):
    pass


class WorkerHung(WorkerError):
    pass


class WorkerSimulatorError(WorkerError):
    """The simulator refused or diverged; the process is alive but the try is spoiled."""


# --- the child process -------------------------------------------------------------------------


def _read_frame(sock: socket.socket) -> Any:
    header = _read_exactly(sock, protocol.HEADER.size)
    return protocol.decode(_read_exactly(sock, protocol.HEADER.unpack(header)[0]))


def _read_exactly(sock: socket.socket, size: int) -> bytes:
    buffer = bytearray()
    while len(buffer) < size:
        chunk = sock.recv(min(_CHUNK, size - len(buffer)))
        if not chunk:
            raise EOFError
        buffer += chunk
    return bytes(buffer)


def serve(sock: socket.socket) -> None:
    """The child's loop: build the simulator a `Start` names, then answer requests until `Close`.

    A later `Start` hands this warm process to the next session (`faea.server.pool`): the imports
    stay, the simulator is reset or rebuilt (`Simulation.start`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when we stop
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # a parent gone mid-reply ends us quietly
    from faea.server.simulation import Simulation

    console = (os.dup(1), os.dup(2))  # where output goes when a Start names no log file
    simulation: Simulation | None = None
    try:
        while True:
            try:
                request = _read_frame(sock)
            except EOFError:
                break
            if isinstance(request, protocol.Close):
                break
            if isinstance(request, protocol.Start):
                _redirect_output(request.log_path, console)
                previous, simulation = simulation, None
                try:
                    simulation = Simulation.start(request, previous)
                except Exception as exc:
                    print(traceback.format_exc(), file=sys.stderr)
                    sock.sendall(protocol.encode(Failed("start", f"{type(exc).__name__}: {exc}")))
                    return  # the handle kills a worker that failed to start
                reply: protocol.Reply = Ok(simulation.info())
            elif simulation is None:
                reply = Failed("internal", f"{type(request).__name__} before Start: no simulator is built")
            else:
                try:
                    reply = Ok(simulation.handle(request))
                except Exception as exc:
                    reply = _failure(exc)
            try:
                sock.sendall(protocol.encode(reply))
            except (BrokenPipeError, ConnectionResetError):
                break  # the server went away: nobody to answer
    finally:
        if simulation is not None:
            simulation.close()


def _redirect_output(log_path: str | None, console: tuple[int, int]) -> None:
    """Send this process's stdout and stderr (and its ffmpeg's) to `log_path`, or back to `console`."""
    sys.stdout.flush()
    sys.stderr.flush()
    if log_path is None:
        os.dup2(console[0], 1)
        os.dup2(console[1], 2)
        return
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)


def _failure(exc: Exception) -> Failed:
    from faea.adapters.errors import SimulatorError

    if isinstance(exc, SimulatorError):
        return Failed("simulator", str(exc))
    print(traceback.format_exc(), file=sys.stderr)
    return Failed("internal", "".join(traceback.format_exception_only(type(exc), exc)).strip())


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
    that runs threads; the benchmark and task travel over the pipe, never on its command line.
    Its stdout goes to `log` (the session's worker log; our stderr by default): on stdio, our
    stdout is the MCP channel, which a printing simulator would corrupt.
    """

    def __init__(self, log: Any = None) -> None:
        ours, theirs = socket.socketpair()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "faea.server.worker", "--fd", str(theirs.fileno())],
            stdin=subprocess.DEVNULL,
            stdout=log or sys.stderr,
            stderr=log or sys.stderr,
            pass_fds=[theirs.fileno()],
        )
        theirs.close()
        ours.setblocking(False)
        self._socket = ours
        self._busy = anyio.Lock()
        self._pending = False  # a call was cut off between its request and its reply
        self.info: protocol.WorkerInfo | None = None
        self.started_with: protocol.Start | None = None
        self.encoder_pid: int | None = None  # the ffmpeg of a running recording
        self.seconds: dict[str, float] = {}  # round-trip time by request type (what the simulator costs)

    @classmethod
    async def start(cls, start: protocol.Start, timeout: float, log: Any = None) -> Worker:
        worker = cls(log)
        await worker.restart(start, timeout)
        return worker

    async def restart(self, start: protocol.Start, timeout: float) -> protocol.WorkerInfo:
        """(Re)build the simulator for `start` in this process; a warm one keeps its imports."""
        self.info = await self.call(start, timeout=timeout, what="starting the simulator")
        self.started_with = start
        return self.info

    @property
    def alive(self) -> bool:
        return self._process.poll() is None

    @property
    def pid(self) -> int:
        return self._process.pid

    @property
    def reusable(self) -> bool:
        """Alive, and in step with its child: no request is left waiting for its reply."""
        return self.alive and not self._pending and self.info is not None

    async def call(self, request: protocol.Request, *, timeout: float, what: str | None = None) -> Any:
        """Send one request and await its reply within `timeout` seconds (the whole reply)."""
        what = what or type(request).__name__.lower()
        async with self._busy:
            lost = False
            began = time.perf_counter()
            self._pending = True  # stays set if the caller is cancelled mid-exchange
            with anyio.move_on_after(timeout) as waited:
                try:
                    await self._send(protocol.encode(request))
                    reply = protocol.decode(await self._receive_frame())
                    self._pending = False
                except (EOFError, OSError):
                    lost = True
            kind = type(request).__name__
            self.seconds[kind] = self.seconds.get(kind, 0.0) + time.perf_counter() - began
            if lost:
                raise await self._crashed(f"during {what}")
            if waited.cancelled_caught:
                self.kill()
                raise WorkerHung(f"the simulator did not answer within {timeout:g} s during {what} and was stopped")
        if isinstance(reply, Ok):
            return reply.value
        if reply.kind == "simulator":
            raise WorkerSimulatorError(reply.message)
        if reply.kind == "start":
            self.kill()
            raise WorkerCrashed(f"the simulator failed to start: {reply.message}")
        raise WorkerError(f"the simulator raised {reply.message}")

    # Both try the socket first and wait only when it would block: a reply that is already there
    # costs no extra turn of the event loop.
    async def _send(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                view = view[self._socket.send(view) :]
            except BlockingIOError:
                await anyio.wait_writable(self._socket)

    async def _receive_exactly(self, size: int) -> bytes:
        buffer = bytearray()
        while len(buffer) < size:
            try:
                chunk = self._socket.recv(min(_CHUNK, size - len(buffer)))
            except BlockingIOError:
                await anyio.wait_readable(self._socket)
                continue
            if not chunk:
                raise EOFError
            buffer += chunk
        return bytes(buffer)

    async def _receive_frame(self) -> bytes:
        (size,) = protocol.HEADER.unpack(await self._receive_exactly(protocol.HEADER.size))
        return await self._receive_exactly(size)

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
        self._socket.close()

    async def close(self, timeout: float = 5.0) -> None:
        if self._process.poll() is None:
            with contextlib.suppress(OSError):
                self._socket.send(protocol.encode(protocol.Close()))
            with anyio.move_on_after(timeout):
                while self._process.poll() is None:
                    await anyio.sleep(0.02)
        self.kill()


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


def main() -> None:
    parser = argparse.ArgumentParser(description="faea simulator worker (started by the server)")
    parser.add_argument("--fd", type=int, required=True)
    args = parser.parse_args()
    serve(socket.socket(fileno=args.fd))


if __name__ == "__main__":
    # Run from the package module, not __main__, so pickled protocol messages keep their names.
    from faea.server import worker

    worker.main()
