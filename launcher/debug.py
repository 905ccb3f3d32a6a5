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
import difflib
import json
import shlex
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

HELP = """commands (the tools, over MCP):
  reset [SEED]                          start a try
  obs [CAMERA]                          get_obs (with CAMERA, the image is saved in the session folder)
  step X Y Z GRIPPER [MAX_STEPS] [TOLERANCE] [yaw=DEG] [orientation=R,P,Y]
  success                               check_success
  record start [CAMERA] | record stop
  call TOOL {JSON ARGUMENTS}            any tool with any arguments (waypoints, angle_tolerance, ...)
  pretty on|off                         indented JSON (default: one line)
  help | quit"""
COMMANDS = ("reset", "obs", "step", "success", "record", "call", "pretty", "help", "quit")
ALIASES = {"get_obs": "obs", "check_success": "success", "exit": "quit"}
HISTORY = Path.home() / ".faea_debug_history"
INTERRUPTED = (
    "(interrupted: the call is cancelled; a running step stops at its next control step, what it ran counts, "
    "and the next result lists it under cancelled_calls)"
)


class UsageError(ValueError):
    pass


def _step_arguments(args: list[str]) -> dict[str, Any]:
    positional = [a for a in args if "=" not in a]
    named = dict(a.split("=", 1) for a in args if "=" in a)
    if len(positional) not in (4, 5, 6):
        raise UsageError("usage: step X Y Z GRIPPER [MAX_STEPS] [TOLERANCE] [yaw=DEG] [orientation=R,P,Y]")
    arguments: dict[str, Any] = {"target": [float(v) for v in positional[:3]], "gripper": float(positional[3])}
    if len(positional) > 4:
        arguments["max_steps"] = int(positional[4])
    if len(positional) > 5:
        arguments["tolerance"] = float(positional[5])
    if "orientation" in named:
        arguments["orientation"] = [float(v) for v in named.pop("orientation").split(",")]
    if "yaw" in named:  # keep roll and pitch pointing down: the common case
        arguments["orientation"] = [180.0, 0.0, float(named.pop("yaw"))]
    if named:
        raise UsageError(f"unknown option(s) {', '.join(named)}; step takes yaw= and orientation=")
    return arguments


def parse(line: str) -> tuple[str, dict[str, Any]] | None:
    """A REPL line as (tool, arguments); None for an empty line. Raises UsageError with usage."""
    if line.strip().startswith("call "):  # the JSON keeps its quotes: no shell-style splitting
        _, tool, *rest = line.strip().split(None, 2)
        try:
            return tool, json.loads(rest[0] if rest else "{}")
        except json.JSONDecodeError as exc:
            raise UsageError(f"call {tool}: the arguments are not JSON ({exc})") from None
    try:
        words = shlex.split(line)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if not words:
        return None
    command, args = ALIASES.get(words[0], words[0]), words[1:]
    try:
        if command == "reset":
            return "reset", ({"seed": int(args[0])} if args else {})
        if command == "obs":
            return "get_obs", ({"camera": args[0]} if args else {})
        if command == "step":
            return "step", _step_arguments(args)
        if command == "success":
            return "check_success", {}
        if command == "record" and args and args[0] in ("start", "stop"):
            return "record", {"action": args[0], **({"camera": args[1]} if len(args) > 1 else {})}
    except ValueError as exc:
        raise UsageError(f"{exc}\n{HELP}") from None
    close = difflib.get_close_matches(command, [*COMMANDS, *ALIASES], n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise UsageError(f"unknown command {command!r}{hint}\n{HELP}")


def _completer(text: str, state: int) -> str | None:
    matches = [c for c in (*COMMANDS, *ALIASES) if c.startswith(text)]
    return matches[state] if state < len(matches) else None


def _enable_line_editing() -> None:
    try:
        import readline
    except ImportError:  # not on every platform: plain input() still works
        return
    with contextlib.suppress(OSError):
        readline.read_history_file(HISTORY)
    readline.set_completer(_completer)
    readline.parse_and_bind("tab: complete")


def _save_history() -> None:
    with contextlib.suppress(ImportError, OSError):
        import readline

        readline.write_history_file(HISTORY)


class Printer:
    """Tool results as the REPL shows them; images go to files in the session folder."""

    def __init__(self, session_dir: Path, write: Callable[[str], None]) -> None:
        self.session_dir = session_dir
        self.write = write
        self.pretty = False
        self.images = 0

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
                    text = json.dumps(json.loads(text), indent=1 if self.pretty else None)
                self.write(("ERROR: " if result.is_error else "") + text)
            elif block.type == "image":
                self.images += 1
                path = self.session_dir / "images" / f"obs-{self.images:03d}.png"
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(base64.b64decode(block.data))
                self.write(f"(image saved to {path})")


def repl(server: Any, session_dir: Path, read_line: Callable[[str], str] = input, write: Any = print) -> None:
    """Run the REPL against `faea serve` started from `server` (stdio parameters); blocks until quit."""
    import anyio
    from anyio.from_thread import start_blocking_portal
    from mcp.client import Client

    _enable_line_editing()
    printer = Printer(session_dir, write)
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
            printer.write(HELP)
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
