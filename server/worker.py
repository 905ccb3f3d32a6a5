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
import select
import signal
import socket
import subprocess
import sys
import time
import traceback
from collections import deque
from typing import Any

import anyio

from faea.server import protocol
from faea.server.files import capped
from faea.server.protocol import Failed, Ok

# A child reads and writes whole frames; the handle's side is non-blocking.
_CHUNK = 1 << 20
# A simulator's error message reaches the model cut to this many characters, and its log to these.
MAX_MESSAGE = 2000
MAX_LOGGED = 20000
# A cancelled or timed-out request has this long to answer (a step stops after its current control
# step) before its process is stopped as hung.
CANCEL_GRACE_S = 5.0


class WorkerError(RuntimeError):
    """The worker could not answer; subclasses say why."""


class WorkerCrashed(WorkerError):
    pass


class WorkerHung(WorkerError):
    pass


class WorkerSimulatorError(WorkerError):
    """The simulator refused or diverged; the process is alive but the try is spoiled."""


# --- the child process -------------------------------------------------------------------------


def _read_frame(sock: socket.socket) -> tuple[int, Any]:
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


class _Inbox:
    """The child's side of the socket: requests in order, and a running request's `Cancel`.

    While a request runs, `stop_requested` looks at the socket (at most every `POLL_S` seconds, so a
    fast simulator pays one clock read per control step) for a `Cancel` naming that request. A `Close`
    that arrives meanwhile also stops it, and is kept for the loop. A `Cancel` for a request already
    answered is dropped.
    """

    POLL_S = 0.02

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self._queued: deque[tuple[int, Any]] = deque()
        self._running: int | None = None
        self._stopped = False
        self._next_poll = 0.0

    def next_request(self) -> tuple[int, Any]:
        """The next request to answer (blocks); `Cancel` frames of finished requests are skipped."""
        while True:
            request_id, message = self._queued.popleft() if self._queued else _read_frame(self.sock)
            if not isinstance(message, protocol.Cancel):
                self._running, self._stopped = request_id, False
                return request_id, message

    def stop_requested(self) -> bool:
        if self._stopped:
            return True
        clock = time.monotonic()
        if clock < self._next_poll:
            return False
        self._next_poll = clock + self.POLL_S
        while select.select([self.sock], [], [], 0)[0]:
            try:
                request_id, message = _read_frame(self.sock)
            except EOFError:  # the server went away: nobody waits for the rest of this request
                self._stopped = True
                self._queued.append((0, protocol.Close()))
                break
            if isinstance(message, protocol.Cancel):
                self._stopped = self._stopped or request_id == self._running
            else:
                self._stopped = self._stopped or isinstance(message, protocol.Close)
                self._queued.append((request_id, message))
        return self._stopped


def serve(sock: socket.socket) -> None:
    """The child's loop: build the simulator a `Start` names, then answer requests until `Close`.

    A later `Start` hands this warm process to the next session (`faea.server.pool`): the imports
    stay, the simulator is reset or rebuilt (`Simulation.start`).
    """
    # The parent decides when we stop: a host's Ctrl-C or SIGTERM to the whole process group must not
    # kill a simulator in the middle of the step whose result the parent is about to save. If the
    # parent itself dies, so do we (Linux's parent-death signal; elsewhere the socket's EOF does it).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # a parent gone mid-reply ends us quietly
    _die_with_parent()
    from faea.server.simulation import Simulation

    console = (os.dup(1), os.dup(2))  # where output goes when a Start names no log file
    inbox = _Inbox(sock)
    simulation: Simulation | None = None
    try:
        while True:
            try:
                request_id, request = inbox.next_request()
            except EOFError:
                break
            if isinstance(request, protocol.Close):
                break
            if isinstance(request, protocol.Reset) and request.log_path is not None:
                _redirect_output(request.log_path, console)
            if isinstance(request, protocol.Start):
                _redirect_output(request.log_path, console)
                previous, simulation = simulation, None
                try:
                    simulation = Simulation.start(request, previous)
                except Exception as exc:
                    print(traceback.format_exc(), file=sys.stderr)
                    failed = Failed("start", capped(f"{type(exc).__name__}: {exc}", MAX_MESSAGE))
                    sock.sendall(protocol.encode(request_id, failed))
                    return  # the handle kills a worker that failed to start
                reply: protocol.Reply = Ok(simulation.info())
            elif simulation is None:
                reply = Failed("internal", f"{type(request).__name__} before Start: no simulator is built")
            else:
                try:
                    reply = Ok(simulation.handle(request, inbox.stop_requested))
                except Exception as exc:
                    reply = _failure(exc)
            try:
                sock.sendall(protocol.encode(request_id, reply))
            except (BrokenPipeError, ConnectionResetError):
                break  # the server went away: nobody to answer
    finally:
        if simulation is not None:
            simulation.close()


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent exits (`prctl(PR_SET_PDEATHSIG)`)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    if os.getppid() == 1:  # the parent was already gone before the request took effect
        os._exit(1)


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
    """A failed request's reply: its message capped (`MAX_MESSAGE`), the whole traceback in the log."""
    from faea.adapters.errors import SimulatorError

    if isinstance(exc, SimulatorError):
        print(capped(f"simulator error: {exc}", MAX_LOGGED), file=sys.stderr)
        return Failed("simulator", capped(str(exc), MAX_MESSAGE))
    print(capped(traceback.format_exc(), MAX_LOGGED), file=sys.stderr)
    return Failed("internal", capped("".join(traceback.format_exception_only(type(exc), exc)).strip(), MAX_MESSAGE))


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
        self._last_id = 0
        self._running: int | None = None  # the request awaiting its reply
        self._sent = False  # ... and it has gone out whole
        self._waiting: anyio.CancelScope | None = None  # the wait for its reply
        self._abandoned: int | None = None  # a request whose caller gave up before its reply came
        self.stopped_by: str | None = None  # why the last call was asked to stop: "interrupt", "timeout"
        self.info: protocol.WorkerInfo | None = None
        self.started_with: protocol.Start | None = None
        self.log_path: str | None = None  # where the simulator's output goes (a Start or Reset sets it)
        self.encoder_pid: int | None = None  # the ffmpeg of a running recording
        self.seconds: dict[str, float] = {}  # round-trip time by request type (what the simulator costs)

    @classmethod
    async def start(cls, start: protocol.Start, timeout: float, log: Any = None) -> Worker:
        worker = cls(log)
        try:
            await worker.restart(start, timeout)
        except BaseException:
            worker.kill()  # cancelled or failed while building: nobody will hold this process
            raise
        return worker

    async def restart(self, start: protocol.Start, timeout: float) -> protocol.WorkerInfo:
        """(Re)build the simulator for `start` in this process; a warm one keeps its imports."""
        self.info = await self.call(start, timeout=timeout, what="starting the simulator")
        self.started_with = start
        self.log_path = start.log_path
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
        return self.alive and self._abandoned is None and self._running is None and self.info is not None

    def interrupt(self) -> bool:
        """Ask the running request to stop: a `Step` ends after its current control step and answers
        with what it ran. Its reply is then awaited at most `CANCEL_GRACE_S` more before the process
        is stopped as hung. False when no request is running."""
        if self._running is None:
            return False
        if self.stopped_by is None:
            self.stopped_by = "interrupt"
            if self._sent:
                self._send_cancel(self._running)
        if self._waiting is not None:
            self._waiting.deadline = min(self._waiting.deadline, anyio.current_time() + CANCEL_GRACE_S)
        return True

    async def call(self, request: protocol.Request, *, timeout: float, what: str | None = None) -> Any:
        """Send one request and await its reply within `timeout` seconds (the whole reply).

        At the timeout a running `Step` is asked to stop, and its reply (what it ran) is still taken
        if it comes within `CANCEL_GRACE_S`; `stopped_by` then says "timeout". A caller cancelled
        mid-call leaves its reply to be drained, unread, before the next request: no reply is ever
        handed to another call.
        """
        what = what or type(request).__name__.lower()
        async with self._busy:
            began = time.perf_counter()
            self._last_id += 1
            request_id = self._last_id
            self._running, self._sent, self.stopped_by = request_id, False, None
            try:
                reply = await self._exchange(request_id, request, timeout, what)
            except (EOFError, OSError):
                raise await self._crashed(f"during {what}") from None
            finally:
                self._running = None
                self._waiting = None
                kind = type(request).__name__
                self.seconds[kind] = self.seconds.get(kind, 0.0) + time.perf_counter() - began
        if isinstance(reply, Ok):
            return reply.value
        if reply.kind == "simulator":
            raise WorkerSimulatorError(reply.message)
        if reply.kind == "start":
            self.kill()
            raise WorkerCrashed(f"the simulator failed to start: {reply.message}")
        raise WorkerError(f"the simulator raised {reply.message}")

    async def _exchange(self, request_id: int, request: protocol.Request, timeout: float, what: str) -> Any:
        if self._abandoned is not None:
            await self._drain(timeout, what)
        # The request goes out whole even if our caller is cancelled meanwhile: half a frame would
        # garble every later exchange.
        with anyio.CancelScope(shield=True), anyio.move_on_after(timeout) as sending:
            await self._send(protocol.encode(request_id, request))
        if sending.cancelled_caught:
            raise self._hung(f"the simulator did not take a request within {timeout:g} s during {what}")
        self._sent = True
        if self.stopped_by is not None:  # interrupted while it was being sent
            self._send_cancel(request_id)
        try:
            with anyio.CancelScope(deadline=anyio.current_time() + timeout) as waiting:
                self._waiting = waiting
                return await self._reply_to(request_id)
        except anyio.get_cancelled_exc_class():
            self._abandoned = request_id  # our caller gave up: the reply is drained before the next request
            self._send_cancel(request_id)
            raise
        if self.stopped_by is None:  # the timeout: a step stops at its next control step and answers
            self.stopped_by = "timeout"
            self._send_cancel(request_id)
            with anyio.move_on_after(CANCEL_GRACE_S):
                return await self._reply_to(request_id)
        if self.stopped_by == "timeout":
            message = f"the simulator did not answer within {timeout:g} s during {what} (nor {CANCEL_GRACE_S:g} s after"
            raise self._hung(f"{message} it was asked to stop)")
        raise self._hung(
            f"the simulator did not stop within {CANCEL_GRACE_S:g} s after the call was cancelled ({what})"
        )

    async def _drain(self, timeout: float, what: str) -> None:
        """Read, and drop, the reply of the request whose caller gave up on it."""
        abandoned = self._abandoned
        assert abandoned is not None
        with anyio.move_on_after(min(timeout, CANCEL_GRACE_S)):
            await self._reply_to(abandoned)
            self._abandoned = None
            return
        raise self._hung(f"the simulator did not finish a cancelled request within {CANCEL_GRACE_S:g} s before {what}")

    async def _reply_to(self, request_id: int) -> Any:
        reply_id, reply = protocol.decode(await self._receive_frame())
        if reply_id != request_id:
            self.kill()
            raise WorkerCrashed(
                f"the simulator answered request {reply_id} while request {request_id} awaited its reply "
                "(the exchange is out of step) and was stopped"
            )
        return reply

    def _send_cancel(self, request_id: int) -> None:
        """A `Cancel` frame, sent at once: it is small, and the child reads every frame it is sent."""
        frame = protocol.encode(request_id, protocol.Cancel())
        with contextlib.suppress(OSError):
            self._socket.settimeout(1.0)
            try:
                self._socket.sendall(frame)
            finally:
                self._socket.setblocking(False)

    def _hung(self, message: str) -> WorkerHung:
        self.kill()
        return WorkerHung(f"{message} and was stopped")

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
        self._abandoned = None  # nothing more will come from this process

    async def close(self, timeout: float = 5.0) -> None:
        if self._process.poll() is None:
            with contextlib.suppress(OSError):
                self._socket.send(protocol.encode(0, protocol.Close()))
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
