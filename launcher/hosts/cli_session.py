"""One session of a host CLI that prints its events as JSON lines (``codex exec --json``, ``gemini
--output-format stream-json``): started in its own process group, every stdout line kept as it came
(``transcript.jsonl``: the host's own format), its stderr in ``cli_stderr.log``, stopped at the time
limit or when the caller's event handler says so (the turn limit), and never left running.

Stopping asks the CLI first (SIGTERM, so it can close its MCP servers, which then write their
session files), then its whole process group, then kills what is left.
"""

from __future__ import annotations

import json
import math
import os
import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import anyio
from anyio.abc import Process
from anyio.streams.buffered import BufferedByteReceiveStream

# A CLI's JSON line can carry a whole tool result (an image, as base64): allow that much.
MAX_LINE_BYTES = 64 * 1024 * 1024
GRACE_S = 5.0  # for the CLI, then for its process group, to end on SIGTERM

EventHandler = Callable[[dict[str, Any]], "str | None"]  # an event in; a stop reason out, or None


@dataclass(frozen=True)
class CliExit:
    returncode: int | None
    stopped: str | None  # "time_limit", or the reason the event handler gave; None: the CLI ended itself
    stderr_tail: str


async def run_cli(
    argv: list[str], env: dict[str, str], cwd: Path, folder: Path, time_limit_s: float | None, on_event: EventHandler
) -> CliExit:
    """Run `argv` in `cwd` to its end (or its stop), feeding each JSON event of its stdout to `on_event`."""
    stopped: str | None = None
    stderr_path = folder / "cli_stderr.log"
    with open(stderr_path, "ab") as stderr, open(folder / "transcript.jsonl", "ab") as transcript:
        process = await anyio.open_process(
            argv, stdin=None, stdout=-1, stderr=stderr, cwd=cwd, env=env, start_new_session=True
        )
        try:
            with anyio.move_on_after(math.inf if time_limit_s is None else time_limit_s) as deadline:
                stopped = await _read_events(process, transcript, on_event)
            if deadline.cancelled_caught:
                stopped = "time_limit"
        finally:
            with anyio.CancelScope(shield=True):
                await _stop(process)
    return CliExit(process.returncode, stopped, _tail(stderr_path))


async def _read_events(process: Process, transcript: Any, on_event: EventHandler) -> str | None:
    assert process.stdout is not None
    lines = BufferedByteReceiveStream(process.stdout)
    while True:
        try:
            line = await lines.receive_until(b"\n", MAX_LINE_BYTES)
        except (anyio.EndOfStream, anyio.IncompleteRead):
            return None
        transcript.write(line + b"\n")
        transcript.flush()
        try:
            event = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line of plain text among the events (a warning): kept above, not an event
        if isinstance(event, dict) and (reason := on_event(event)):
            return reason


async def _stop(process: Process) -> None:
    """End the CLI and everything it started (its MCP servers), gently first: the CLI on SIGTERM, what
    it left in its process group given the time to finish (a server writing its files), then SIGTERM,
    then SIGKILL."""
    if process.returncode is None:
        _signal(process.pid, signal.SIGTERM, group=False)
        with anyio.move_on_after(GRACE_S):
            await process.wait()
    for sig in (None, signal.SIGTERM, signal.SIGKILL):
        if sig is not None:
            _signal(process.pid, sig, group=True)
        if await _group_ended(process.pid):
            break
    if process.returncode is None:
        await process.wait()


async def _group_ended(pgid: int) -> bool:
    with anyio.move_on_after(GRACE_S):
        while True:
            try:
                os.killpg(pgid, 0)
            except ProcessLookupError:
                return True
            await anyio.sleep(0.05)
    return False


def _signal(pid: int, sig: signal.Signals, group: bool) -> None:
    try:
        if group:
            os.killpg(pid, sig)  # the CLI leads its own group (start_new_session)
        else:
            os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _tail(path: Path, chars: int = 4000) -> str:
    try:
        text = path.read_bytes()[-chars:].decode(errors="replace")
    except OSError:
        return ""
    return text
