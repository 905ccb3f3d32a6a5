"""The simulator worker's own process: `serve` answers the server's requests, one at a time.

Started by `faea.server.worker.handle.Worker` as ``python -m faea.server.child --fd N`` (a fresh interpreter,
never a fork of the threaded server); `faea.server.protocol` documents the exchange. While a request
runs, `_Inbox` watches the socket for that request's `Cancel`, so a step stops at its next control step.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import signal
import socket
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable
from typing import Any

from faea.server import protocol
from faea.server.files import capped
from faea.server.protocol import Failed, Ok

_CHUNK = 1 << 20  # a child reads and writes whole frames
# A simulator's error message reaches the model cut to this many characters, and its log to these.
MAX_MESSAGE = 2000
MAX_LOGGED = 20000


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
        self._done = self._total = 0  # control steps of the running request, and at most how many
        self._next_progress = 0.0
        self.watch: protocol.Watch | None = None  # the live view's frames (`protocol.Watch`)
        self.render: Callable[[protocol.Watch], protocol.Frame] | None = None  # set once a simulator is built
        self._busy = 0.0  # seconds spent stepping since the last live-view frame
        self._frame_after = 0.0  # ... that the next frame waits for
        self._tick = 0.0

    def next_request(self) -> tuple[int, Any]:
        """The next request to answer (blocks); `Cancel` frames of finished requests are skipped."""
        while True:
            request_id, message = self._queued.popleft() if self._queued else _read_frame(self.sock)
            if isinstance(message, protocol.Watch):
                self._set_watch(message)
            elif not isinstance(message, protocol.Cancel):
                self._running, self._stopped = request_id, False
                self._done, self._total = 0, _planned_steps(message)
                self._tick = time.monotonic()
                self._next_progress = self._tick + protocol.FIRST_PROGRESS_S
                return request_id, message

    def after_step(self) -> bool:
        """After each control step of the running request: whether to stop it (a `Cancel` came); now
        and then (`protocol.PROGRESS_EVERY_S`), a `Progress` frame saying how far it got."""
        self._done += 1
        clock = time.monotonic()
        if clock >= self._next_progress and self._running is not None:
            self._next_progress = clock + protocol.PROGRESS_EVERY_S
            with contextlib.suppress(OSError):
                self.sock.sendall(protocol.encode(self._running, protocol.Progress(self._done, self._total)))
        self._busy += clock - self._tick
        self._tick = clock
        if self.watch is not None and self._busy >= self._frame_after:
            self._send_frame()
        return self.stop_requested()

    def _send_frame(self) -> None:
        """A live-view frame; the next after `Watch.every_s` more seconds of stepping, and late enough that
        rendering takes at most `protocol.WATCH_SHARE` of the stepping time (the requests' own time, so
        the agent's calls slow by at most that share however they are spaced)."""
        watch = self.watch
        if watch is None or watch.camera is None or self.render is None or self._running is None:
            return
        began = time.monotonic()
        try:
            frame = self.render(watch)
        except Exception as exc:  # a camera the simulator lacks: the view goes dark, the request goes on
            print(f"live view: no frame from camera {watch.camera!r}: {exc}", file=sys.stderr)
            self.watch = None
            return
        with contextlib.suppress(OSError):
            self.sock.sendall(protocol.encode(self._running, frame))
        self._tick = time.monotonic()
        self._busy, self._frame_after = 0.0, max(watch.every_s, (self._tick - began) / protocol.WATCH_SHARE)

    def _set_watch(self, watch: protocol.Watch) -> None:
        self.watch = watch if watch.camera is not None else None
        self._busy, self._frame_after = 0.0, 0.0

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
            elif isinstance(message, protocol.Watch):
                self._set_watch(message)
            else:
                self._stopped = self._stopped or isinstance(message, protocol.Close)
                self._queued.append((request_id, message))
        return self._stopped


def serve(sock: socket.socket) -> None:
    """The child's loop: build the simulator a `Start` names, then answer requests until `Close`.

    A later `Start` hands this warm process to the next session (`faea.server.worker.pool`): the imports
    stay, the simulator is reset or rebuilt (`Simulation.start`).
    """
    # The parent decides when we stop: a host's Ctrl-C or SIGTERM to the whole process group must not
    # kill a simulator in the middle of the step whose result the parent is about to save. If the
    # parent itself dies, so do we (Linux's parent-death signal; elsewhere the socket's EOF does it).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # a parent gone mid-reply ends us quietly
    _die_with_parent()
    from faea.server.child.simulation import Simulation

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
                inbox.render = simulation.live_frame
            elif simulation is None:
                reply = Failed("internal", f"{type(request).__name__} before Start: no simulator is built")
            else:
                try:
                    reply = Ok(simulation.handle(request, inbox.after_step))
                except Exception as exc:
                    reply = _failure(exc)
            try:
                sock.sendall(protocol.encode(request_id, reply))
            except (BrokenPipeError, ConnectionResetError):
                break  # the server went away: nobody to answer
    finally:
        if simulation is not None:
            simulation.close()


def _planned_steps(request: Any) -> int:
    """The control steps a `Step` runs at most (0 for other requests)."""
    if not isinstance(request, protocol.Step):
        return 0
    return min(sum(s.max_steps for s in request.segments), request.steps_left)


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
    from faea.contract.errors import SimulatorError

    if isinstance(exc, SimulatorError):
        print(capped(f"simulator error: {exc}", MAX_LOGGED), file=sys.stderr)
        return Failed("simulator", capped(str(exc), MAX_MESSAGE))
    print(capped(traceback.format_exc(), MAX_LOGGED), file=sys.stderr)
    return Failed("internal", capped("".join(traceback.format_exception_only(type(exc), exc)).strip(), MAX_MESSAGE))


def main() -> None:
    parser = argparse.ArgumentParser(description="faea simulator worker (started by the server)")
    parser.add_argument("--fd", type=int, required=True)
    args = parser.parse_args()
    serve(socket.socket(fileno=args.fd))
