"""One session of a host CLI that prints its events as JSON lines (``codex exec --json``, ``gemini
--output-format stream-json``): started in its own process group, every stdout line kept as it came
(``transcript.jsonl``: the host's own format), its stderr in ``cli_stderr.log``, stopped at the time
limit or when the caller's event handler says so (the turn limit), and never left running.

A stop is immediate (asked nicely, a CLI goes on running tool calls while it winds down): see `_stop`.
"""

from __future__ import annotations

import contextlib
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
GRACE_S = 5.0  # for what the CLI left running (its MCP servers) to end, before each signal

EventHandler = Callable[[dict[str, Any]], "str | None"]  # an event in; a stop reason out, or None


@dataclass(frozen=True)
class CliExit:
    returncode: int | None
    stopped: str | None  # "time_limit", or the reason the event handler gave; None: the CLI ended itself
    stderr_tail: str


async def run_cli(
    argv: list[str],
    env: dict[str, str],
    folder: Path,
    server_argv: list[str],
    time_limit_s: float | None,
    on_event: EventHandler,
) -> CliExit:
    """Run `argv` in `folder` to its end (or its stop), feeding each JSON event of its stdout to `on_event`;
    `server_argv` names our MCP server's processes, which a stop lets end by themselves."""
    stopped: str | None = None
    stderr_path = folder / "cli_stderr.log"
    with open(stderr_path, "ab") as stderr, open(folder / "transcript.jsonl", "ab") as transcript:
        process = await anyio.open_process(
            argv, stdin=None, stdout=-1, stderr=stderr, cwd=folder, env=env, start_new_session=True
        )
        try:
            with anyio.move_on_after(math.inf if time_limit_s is None else time_limit_s) as deadline:
                stopped = await _read_events(process, transcript, on_event)
                if stopped is None:  # its output ended: let it close its servers and exit by itself
                    with anyio.move_on_after(GRACE_S):
                        await process.wait()
            if deadline.cancelled_caught:
                stopped = "time_limit"
        finally:
            with anyio.CancelScope(shield=True):
                await _stop(process, server_argv)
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


async def _stop(process: Process, server_argv: list[str]) -> None:
    """End the CLI and everything it started. All of it is frozen at once (SIGSTOP: no tool call more),
    then everything but our MCP servers (the processes running `server_argv`, and theirs) is killed, and
    the servers, let go, end as on any disconnect (their stdin closed), given the time to write their
    files, then SIGTERM, then SIGKILL. The CLI's descendants and its process group are looked for both:
    Codex starts its servers in process groups of their own, npm shims run the real CLI as a child."""
    tree = {process.pid} | descendants(process.pid) | group_members(process.pid)
    kept = {pid for pid in tree if _argv(pid) == server_argv}
    kept |= {child for pid in kept for child in descendants(pid)}
    for sig, pids in ((signal.SIGSTOP, tree), (signal.SIGKILL, tree - kept), (signal.SIGCONT, kept)):
        for pid in pids:
            _kill(pid, sig)
    if process.returncode is None:
        await process.wait()
    left = kept
    for sig in (None, signal.SIGTERM, signal.SIGKILL):
        for pid in left if sig is not None else ():
            _kill(pid, sig)
        with anyio.move_on_after(GRACE_S):
            while left := {pid for pid in left if running(pid)}:
                await anyio.sleep(0.05)
        if not left:
            return


def _kill(pid: int, sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, sig)


def _argv(pid: int) -> list[str]:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as cmdline:
            return [part.decode(errors="replace") for part in cmdline.read().split(b"\0")[:-1]]
    except OSError:
        return []


def _processes() -> dict[int, tuple[int, int, str]]:
    """Every process's (parent, process group, state), from /proc."""
    found = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()  # after "pid (command)"
        except OSError:
            continue  # ended meanwhile
        found[int(entry.name)] = (int(fields[1]), int(fields[2]), fields[0])
    return found


def descendants(pid: int) -> set[int]:
    table = _processes()
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, (parent, _, _) in table.items() if parent in frontier} - found
        found |= frontier
    return found


def group_members(pgid: int) -> set[int]:
    return {pid for pid, (_, group, _) in _processes().items() if group == pgid and pid != pgid}


def running(pid: int) -> bool:
    """Alive and not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _tail(path: Path, chars: int = 4000) -> str:
    try:
        text = path.read_bytes()[-chars:].decode(errors="replace")
    except OSError:
        return ""
    return text
