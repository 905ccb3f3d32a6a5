"""The commands of `faea debug`: each line parsed to one tool call, each command's help, tab completion.

A command's arguments are checked here, and a mistake is one line naming what was wrong and the
command's usage (`help COMMAND` has its details). `step` defaults to `DEFAULT_STEPS` control steps
(a whole motion, and time for the gripper to act), and takes the gripper as a number or a word.
"""

from __future__ import annotations

import difflib
import json
import shlex
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

DEFAULT_STEPS = 100
GRIPPER_WORDS = {"open": -1.0, "opened": -1.0, "close": 1.0, "closed": 1.0}


@dataclass(frozen=True)
class Command:
    usage: str
    summary: str
    details: str = ""


COMMANDS: dict[str, Command] = {
    "reset": Command("reset [SEED] [task=ID]", "start a try", "SEED: the episode seed; task= switches the task."),
    "obs": Command("obs [CAMERA]", "get_obs (with CAMERA, the image is saved in the session folder)"),
    "step": Command(
        "step X Y Z GRIPPER [MAX_STEPS] [TOLERANCE] [yaw=DEG] [orientation=R,P,Y]",
        "move the hand",
        f"X Y Z: the absolute target (m). GRIPPER: -1..1 (-1 open, +1 closed) or open/closed. MAX_STEPS: "
        f"control steps at most (default {DEFAULT_STEPS}). TOLERANCE: stop once this close (m). yaw=DEG keeps "
        "the hand pointing down and turns it; orientation=R,P,Y sets roll, pitch, yaw (deg).",
    ),
    "success": Command("success", "check_success"),
    "record": Command("record start [CAMERA] | record stop", "film the current try (mp4 in the session folder)"),
    "call": Command(
        "call TOOL {JSON ARGUMENTS}",
        "any tool with any arguments (waypoints, angle_tolerance, ...)",
        'e.g. call step {"target": [0, 0, 0.2], "gripper": -1, "max_steps": 50}',
    ),
    "skill": Command(
        "skill NAME ARG...",
        "a skill tool (faea debug --tools skills): pick OBJ | place OBJ TARGET [on|in] | push OBJ TARGET | "
        "open/close/turn_on/turn_off FIXTURE",
        "Names as reset's geometry and goal give them. The skill runs as steps of this try; its result says "
        "done, or failed with a reason and what to try next.",
    ),
    "pretty": Command("pretty on|off", "indented JSON (default: one line)"),
    "help": Command("help [COMMAND]", "this list, or one command's details"),
    "quit": Command("quit", "leave (Ctrl-D too)"),
}
ALIASES = {"get_obs": "obs", "check_success": "success", "exit": "quit"}
TOOLS = ("reset", "get_obs", "step", "check_success", "record")
SKILL_PARAMETERS = {  # each skill tool's positional arguments, in order (`faea.server.mcp.skill_tools`)
    "pick": ("object",),
    "place": ("object", "target", "relation"),
    "push": ("object", "target"),
    **{name: ("fixture",) for name in ("open", "close", "turn_on", "turn_off")},
}
STEP_OPTIONS = ("yaw=", "orientation=")
USAGE_WIDTH = 38


def _help_line(command: Command) -> str:
    """A command's usage and summary: side by side, or, for a usage too long for its column, one under the other."""
    if len(command.usage) < USAGE_WIDTH:
        return f"  {command.usage:<{USAGE_WIDTH}}{command.summary}"
    return f"  {command.usage}\n  {'':<{USAGE_WIDTH}}{command.summary}"


HELP = "commands (the tools, over MCP):\n" + "\n".join(_help_line(c) for c in COMMANDS.values())
MAX_TOLERANCE = 0.5  # m: what step's `tolerance` accepts


class UsageError(ValueError):
    pass


def help_text(command: str | None = None) -> str:
    if command is None:
        return HELP
    name = ALIASES.get(command, command)
    if name not in COMMANDS:
        raise UsageError(_unknown(name))
    entry = COMMANDS[name]
    return "\n".join(
        line for line in (f"usage: {entry.usage}", f"  {entry.summary}", f"  {entry.details}") if line.strip()
    )


def _unknown(command: str) -> str:
    close = difflib.get_close_matches(command, [*COMMANDS, *ALIASES], n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown command {command!r}{hint}; `help` lists the commands"


def _number(text: str, what: str, command: str, kind: Callable[[str], Any] = float) -> Any:
    try:
        return kind(text)
    except ValueError:
        expected = "a whole number" if kind is int else "a number"
        raise UsageError(
            f"{command}: {what} must be {expected}, got {text!r}; usage: {COMMANDS[command].usage}"
        ) from None


def _gripper(text: str) -> float:
    if text.lower() in GRIPPER_WORDS:
        return GRIPPER_WORDS[text.lower()]
    words = "/".join(GRIPPER_WORDS)
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"step: GRIPPER must be a number in -1..1 or one of {words}, got {text!r}") from None


def _step_arguments(args: list[str]) -> dict[str, Any]:
    positional = [a for a in args if "=" not in a]
    named = dict(a.split("=", 1) for a in args if "=" in a)
    if len(positional) not in (4, 5, 6):
        raise UsageError(f"usage: {COMMANDS['step'].usage} (`help step` for details)")
    target = [_number(v, f"{axis} (m)", "step") for v, axis in zip(positional[:3], "XYZ", strict=True)]
    arguments: dict[str, Any] = {"target": target, "gripper": _gripper(positional[3])}
    arguments["max_steps"] = _number(positional[4], "MAX_STEPS", "step", int) if len(positional) > 4 else DEFAULT_STEPS
    if len(positional) > 5:
        tolerance = _number(positional[5], "TOLERANCE (m)", "step")
        if not 0 < tolerance <= MAX_TOLERANCE:
            raise UsageError(
                f"step: TOLERANCE must be more than 0 and at most {MAX_TOLERANCE} m, got {positional[5]}; "
                "leave it out to run MAX_STEPS control steps (or until the hand stalls)"
            )
        arguments["tolerance"] = tolerance
    if "orientation" in named:
        angles = named.pop("orientation").split(",")
        arguments["orientation"] = [_number(v, "orientation (deg)", "step") for v in angles]
    if "yaw" in named:  # keep roll and pitch pointing down: the common case
        arguments["orientation"] = [180.0, 0.0, _number(named.pop("yaw"), "yaw (deg)", "step")]
    if named:
        raise UsageError(f"step: unknown option(s) {', '.join(named)}; step takes yaw= and orientation=")
    return arguments


def _reset_arguments(args: list[str]) -> dict[str, Any]:
    arguments: dict[str, Any] = {}
    for arg in args:
        if arg.startswith("task="):
            arguments["task"] = arg.removeprefix("task=")
        elif "seed" not in arguments:
            arguments["seed"] = _number(arg, "SEED", "reset", int)
        else:
            raise UsageError(f"usage: {COMMANDS['reset'].usage}")
    return arguments


def parse(line: str) -> tuple[str, dict[str, Any]] | None:
    """A REPL line as (tool, arguments); None for an empty line. Raises UsageError, one line."""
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
    if command == "reset":
        return "reset", _reset_arguments(args)
    if command == "obs":
        return "get_obs", ({"camera": args[0]} if args else {})
    if command == "step":
        return "step", _step_arguments(args)
    if command == "success":
        return "check_success", {}
    if command == "skill":
        return _skill_call(args)
    if command == "record":
        if not args or args[0] not in ("start", "stop"):
            raise UsageError(f"usage: {COMMANDS['record'].usage}")
        return "record", {"action": args[0], **({"camera": args[1]} if len(args) > 1 else {})}
    raise UsageError(_unknown(command))


def _skill_call(args: list[str]) -> tuple[str, dict[str, Any]]:
    if not args or args[0] not in SKILL_PARAMETERS:
        raise UsageError(f"usage: {COMMANDS['skill'].usage}; skills: {', '.join(SKILL_PARAMETERS)}")
    name, values = args[0], args[1:]
    names = SKILL_PARAMETERS[name]
    required = names[:2] if name == "place" else names
    if not len(required) <= len(values) <= len(names):
        raise UsageError(f"usage: skill {name} {' '.join(n.upper() for n in names)}")
    return name, dict(zip(names, values, strict=False))


@dataclass
class Completer:
    """readline's completer: commands, then per command its cameras, tasks, gripper words and options.
    `cameras` is filled from reset's result; `tasks` is asked for on first use (the catalogue may be slow)."""

    cameras: list[str] = field(default_factory=list)
    tasks: Callable[[], list[str]] = list
    _tasks: list[str] | None = None

    def candidates(self, line: str, text: str) -> list[str]:
        words = line.split()
        if not words or (len(words) == 1 and not line.endswith(" ")):
            return [c for c in (*COMMANDS, *ALIASES) if c.startswith(text)]
        command = ALIASES.get(words[0], words[0])
        options: list[str] = []
        if command in ("obs", "record"):
            options = [*self.cameras, *(("start", "stop") if command == "record" else ())]
        elif command == "step":
            options = [*GRIPPER_WORDS, *STEP_OPTIONS]
        elif command == "reset":
            if text.startswith("task="):
                return [f"task={t}" for t in self.task_names() if t.startswith(text.removeprefix("task="))]
            options = ["task="]
        elif command == "skill":
            options = list(SKILL_PARAMETERS) if len(words) == 1 or (len(words) == 2 and not line.endswith(" ")) else []
        elif command in ("call", "help"):
            options = list((*TOOLS, *SKILL_PARAMETERS) if command == "call" else COMMANDS)
        return [o for o in options if o.startswith(text)]

    def task_names(self) -> list[str]:
        if self._tasks is None:
            self._tasks = self.tasks()
        return self._tasks

    def __call__(self, text: str, state: int) -> str | None:
        import readline

        matches = self.candidates(readline.get_line_buffer(), text)
        return matches[state] if state < len(matches) else None
