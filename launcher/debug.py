"""`faea debug`: a small REPL over the same tools an agent gets, for exploring a task by hand.

The prompt runs in the main thread (readline: line editing, history in ~/.faea_debug_history,
tab completion); the MCP client runs on an event loop in a background thread. Ctrl-C at the
prompt clears the line; Ctrl-C during a call cancels it the way an MCP host does (a running step
stops at its next control step, what it ran counts, and the next result lists it under
``cancelled_calls``) and returns to the prompt; Ctrl-D or `quit` leaves. A call that fails on the
client's side prints one line; its traceback goes to ``debug.log`` in the session folder. Images
from `obs CAMERA` are saved under the session folder with unique names.
"""

from __future__ import annotations

import base64
import contextlib
import json
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from faea.launcher.debug_commands import ALIASES, HELP, Completer, UsageError, help_text, parse

__all__ = ["HELP", "UsageError", "parse", "repl"]

HISTORY = Path.home() / ".faea_debug_history"
INTERRUPTED = (
    "(interrupted: the call is cancelled; a running step stops at its next control step, what it ran counts, "
    "and the next result lists it under cancelled_calls)"
)


def _enable_line_editing(completer: Completer) -> None:
    try:
        import readline
    except ImportError:  # not on every platform: plain input() still works
        return
    with contextlib.suppress(OSError):
        readline.read_history_file(HISTORY)
    readline.set_completer(completer)
    readline.set_completer_delims(" \t")  # task ids hold "/" and "-"
    readline.parse_and_bind("tab: complete")


def _save_history() -> None:
    with contextlib.suppress(ImportError, OSError):
        import readline

        readline.write_history_file(HISTORY)


class Printer:
    """Tool results as the REPL shows them; images go to files in the session folder. A reset's
    cameras become tab completions."""

    def __init__(self, session_dir: Path, write: Callable[[str], None], completer: Completer | None = None) -> None:
        self.session_dir = session_dir
        self.write = write
        self.pretty = False
        self.images = 0
        self.completer = completer

    def failed(self, tool: str, exc: BaseException) -> None:
        """One line for the user; the traceback in the session's debug.log."""
        log = self.session_dir / "debug.log"
        with contextlib.suppress(OSError):
            log.parent.mkdir(parents=True, exist_ok=True)
            with log.open("a") as sink:
                sink.write(f"--- {tool}\n{''.join(traceback.format_exception(exc))}")
        message = str(exc).splitlines()[0] if str(exc) else ""
        self.write(f"ERROR: {tool} failed on the client's side: {type(exc).__name__}: {message} (traceback in {log})")

    def show(self, result: Any) -> None:
        for block in result.content:
            if block.type == "text":
                text = block.text
                with contextlib.suppress(json.JSONDecodeError):
                    value = json.loads(text)
                    if (
                        self.completer is not None
                        and isinstance(value, dict)
                        and isinstance(value.get("cameras"), list)
                    ):
                        self.completer.cameras = [str(c) for c in value["cameras"]]
                    text = json.dumps(value, indent=1 if self.pretty else None)
                self.write(("ERROR: " if result.is_error else "") + text)
            elif block.type == "image":
                self.images += 1
                path = self.session_dir / "images" / f"obs-{self.images:03d}.png"
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(base64.b64decode(block.data))
                self.write(f"(image saved to {path})")


def repl(
    server: Any,
    session_dir: Path,
    read_line: Callable[[str], str] = input,
    write: Any = print,
    tasks: Callable[[], list[str]] = list,
) -> None:
    """Run the REPL against `faea serve` started from `server` (stdio parameters); blocks until quit.
    `tasks` lists the task ids `reset task=` completes."""
    import anyio
    from anyio.from_thread import start_blocking_portal
    from mcp.client import Client

    completer = Completer(tasks=tasks)
    _enable_line_editing(completer)
    printer = Printer(session_dir, write, completer)
    with start_blocking_portal() as portal:
        connected: Any = portal.call(anyio.Event)
        done: Any = portal.call(anyio.Event)
        holder: dict[str, Any] = {}

        async def hold() -> None:  # the client is entered and left in this one task
            async with Client(server) as client:
                holder["client"] = client
                connected.set()
                await done.wait()

        held = portal.start_task_soon(hold)
        portal.call(connected.wait)
        try:
            write(HELP)
            _loop(portal, holder["client"], printer, read_line)
        finally:
            _save_history()
            portal.call(done.set)
            held.result()


def _loop(portal: Any, client: Any, printer: Printer, read_line: Callable[[str], str]) -> None:
    while True:
        try:
            line = read_line("faea> ")
        except EOFError:
            return
        except KeyboardInterrupt:
            printer.write("")  # a fresh prompt, as Python's REPL does
            continue
        words = line.strip().split()
        if words and ALIASES.get(words[0], words[0]) == "quit":
            return
        if words and words[0] == "help":
            try:
                printer.write(help_text(words[1] if len(words) > 1 else None))
            except UsageError as exc:
                printer.write(str(exc))
            continue
        if words and words[0] == "pretty":
            printer.pretty = len(words) > 1 and words[1] == "on"
            continue
        try:
            parsed = parse(line)
        except UsageError as exc:
            printer.write(str(exc))
            continue
        if parsed is None:
            continue
        tool, arguments = parsed
        future = portal.start_task_soon(client.call_tool, tool, arguments)
        try:
            result = future.result()
        except KeyboardInterrupt:
            future.cancel()
            printer.write(INTERRUPTED)
            continue
        except Exception as exc:  # the client's side failed (the server's errors come back as results)
            printer.failed(tool, exc)
            continue
        printer.show(result)
