"""One simulator in its own process, so a segfault or a hang costs a try, never the server.

The server holds a `Worker` (the handle); the child runs `faea.server.child.serve.serve`, which
owns the adapter and answers one request at a time (`faea.server.protocol` documents the exchange). A whole `step`
call, every segment of it, runs inside the child, so it costs one round trip however many
control steps it holds. Replies are read asynchronously with the step timeout covering the whole
reply: a child that stalls halfway through a message costs its own session a timeout and never
blocks the event loop that serves the other sessions.
"""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import time
from typing import Any

import anyio

from faea.server import protocol
from faea.server.protocol import Ok
from faea.server.worker.exits import WorkerCrashed, WorkerError, WorkerHung, WorkerSimulatorError, describe_exit

# A child reads and writes whole frames; the handle's side is non-blocking.
_CHUNK = 1 << 20
# A cancelled or timed-out request has this long to answer (a step stops after its current control
# step) before its process is stopped as hung.
CANCEL_GRACE_S = 5.0


class Worker:
    """A handle on one simulator process, awaited from the server's event loop.

    The child is a fresh interpreter (``python -m faea.server.child``), not a fork of a server
    that runs threads; the benchmark and task travel over the pipe, never on its command line.
    Its stdout goes to `log` (the session's worker log; our stderr by default): on stdio, our
    stdout is the MCP channel, which a printing simulator would corrupt.
    """

    def __init__(self, log: Any = None) -> None:
        ours, theirs = socket.socketpair()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "faea.server.child", "--fd", str(theirs.fileno())],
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
        self._on_progress: Any = None
        self.watch: protocol.Watch | None = None  # the live view's frames asked of the child (`protocol.Watch`)
        self._watch_unsent = False
        self.on_frame: Any = None  # (protocol.Frame) -> None: where the child's live-view frames go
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

    def set_watch(self, watch: protocol.Watch | None) -> None:
        """Ask the child for live-view frames (None: no more). Sent at once, or, while a request is still
        being sent, right after it: a frame never goes out inside another."""
        if watch == self.watch or not self.alive:
            return
        self.watch = watch
        self._watch_unsent = self._running is not None and not self._sent
        if not self._watch_unsent:
            self._send_now(protocol.encode(0, watch or protocol.Watch(None)))

    async def call(
        self, request: protocol.Request, *, timeout: float, what: str | None = None, on_progress: Any = None
    ) -> Any:
        """Send one request and await its reply within `timeout` seconds (the whole reply).

        At the timeout a running `Step` is asked to stop, and its reply (what it ran) is still taken
        if it comes within `CANCEL_GRACE_S`; `stopped_by` then says "timeout". A caller cancelled
        mid-call leaves its reply to be drained, unread, before the next request: no reply is ever
        handed to another call.
        """
        what = what or type(request).__name__.lower()
        self._on_progress = on_progress  # async (steps, total) -> None, for a Step's `Progress` frames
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
        if self._watch_unsent:
            self._watch_unsent = False
            self._send_now(protocol.encode(0, self.watch or protocol.Watch(None)))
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
        while True:
            reply_id, reply = protocol.decode(await self._receive_frame())
            if isinstance(reply, protocol.Frame):
                if self.on_frame is not None:
                    self.on_frame(reply)
                continue
            if not isinstance(reply, protocol.Progress):
                break
            if reply_id == request_id and self._on_progress is not None and self._running == request_id:
                await self._on_progress(reply.steps, reply.total)
        if reply_id != request_id:
            self.kill()
            raise WorkerCrashed(
                f"the simulator answered request {reply_id} while request {request_id} awaited its reply "
                "(the exchange is out of step) and was stopped"
            )
        return reply

    def _send_cancel(self, request_id: int) -> None:
        """A `Cancel` frame, sent at once: it is small, and the child reads every frame it is sent."""
        self._send_now(protocol.encode(request_id, protocol.Cancel()))

    def _send_now(self, frame: bytes) -> None:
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
        return WorkerCrashed(f"the simulator process {describe_exit(code)} {when}")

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
