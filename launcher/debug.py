"""`faea debug`: a small REPL over the same tools an agent gets, for exploring a task by hand."""

from __future__ import annotations

import contextlib
import json
import shlex
from typing import Any

import anyio
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

HELP = """commands (the tools, over MCP):
  reset [SEED]                      start a try
  obs [CAMERA]                      get_obs (the image is saved as obs.png when a camera is given)
  step X Y Z GRIPPER [MAX_STEPS] [TOLERANCE]
  success                           check_success
  record start [CAMERA] | record stop
  help | quit"""


def parse(line: str) -> tuple[str, dict[str, Any]] | None:
    """A REPL line as (tool, arguments); None for an empty line. Raises ValueError with usage."""
    words = shlex.split(line)
    if not words:
        return None
    command, args = words[0], words[1:]
    if command == "reset":
        return "reset", ({"seed": int(args[0])} if args else {})
    if command == "obs":
        return "get_obs", ({"camera": args[0]} if args else {})
    if command == "step":
        if len(args) not in (4, 5, 6):
            raise ValueError("usage: step X Y Z GRIPPER [MAX_STEPS] [TOLERANCE]")
        arguments: dict[str, Any] = {"target": [float(v) for v in args[:3]], "gripper": float(args[3])}
        if len(args) > 4:
            arguments["max_steps"] = int(args[4])
        if len(args) > 5:
            arguments["tolerance"] = float(args[5])
        return "step", arguments
    if command == "success":
        return "check_success", {}
    if command == "record" and args and args[0] in ("start", "stop"):
        return "record", {"action": args[0], **({"camera": args[1]} if len(args) > 1 else {})}
    raise ValueError(f"unknown command {command!r}\n{HELP}")


async def repl(server: StdioServerParameters, read_line: Any = input, write: Any = print) -> None:
    import base64

    async with Client(server) as client:
        write(HELP)
        while True:
            try:
                line = await anyio.to_thread.run_sync(read_line, "faea> ")
            except EOFError:
                return
            if line.strip() in ("quit", "exit"):
                return
            if line.strip() == "help":
                write(HELP)
                continue
            try:
                parsed = parse(line)
            except ValueError as exc:
                write(str(exc))
                continue
            if parsed is None:
                continue
            tool, arguments = parsed
            result = await client.call_tool(tool, arguments)
            for block in result.content:
                if block.type == "text":
                    text = block.text
                    with contextlib.suppress(json.JSONDecodeError):
                        text = json.dumps(json.loads(text), indent=1)
                    write(("ERROR: " if result.is_error else "") + text)
                elif block.type == "image":
                    with open("obs.png", "wb") as image:
                        image.write(base64.b64decode(block.data))
                    write("(image saved to obs.png)")
