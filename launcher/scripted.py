"""The embedded default agent: an MCP client that solves tasks from tool results alone.

It connects exactly as an agent would (the official `mcp` client, over stdio to `faea serve`),
and plays the FAEA loop with a scripted strategy: reset, observe, step, check success, and on
failure try again with finer control (fewer control steps between re-plans).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from faea.launcher.strategies import strategy_for
from faea.launcher.strategies.metaworld import MetaWorldExpert

# Control steps between re-plans, per try: coarse first (few tool calls), finer on a retry.
STEPS_PER_CALL_SCHEDULE = (5, 2, 1)


class ToolCallFailed(RuntimeError):
    pass


async def call(client: Client, tool: str, arguments: dict[str, Any]) -> dict[str, Any]:
    result = await client.call_tool(tool, arguments)
    text = result.content[0].text if result.content else ""
    if result.is_error:
        raise ToolCallFailed(f"{tool} failed: {text}")
    return json.loads(text)


def serve_command(
    benchmark: str, task: str, seed: int, out: Path, extra: list[str] | None = None
) -> StdioServerParameters:
    args = ["-m", "faea.server.cli", "serve", "--benchmark", benchmark, "--task", task]
    args += ["--seed", str(seed), "--out", str(out), "--agent", "scripted", *(extra or [])]
    return StdioServerParameters(command=sys.executable, args=args)


async def solve(client: Client, benchmark: str, task: str, *, video: bool = True) -> dict[str, Any]:
    """Play tries until one succeeds or the schedule is exhausted; returns a short report."""
    tool_calls = 0
    tries = 0
    output_dir = None
    for steps_per_call in STEPS_PER_CALL_SCHEDULE:
        strategy = strategy_for(benchmark, task)
        if isinstance(strategy, MetaWorldExpert):
            strategy.steps_per_call = steps_per_call
        opening = await call(client, "reset", {})
        tries += 1
        tool_calls += 1
        if video:
            recording = await call(client, "record", {"action": "start"})
            output_dir = str(Path(recording["path"]).parent.parent)
            tool_calls += 1
        state = opening["state"]
        steps_left = opening["action"]["max_episode_steps"]
        success = False
        while steps_left > 0 and not success:
            move = strategy.next_move(state)
            result = await call(client, "step", move.arguments())
            tool_calls += 1
            state, steps_left, success = result["state"], result["steps_left"], result["success"]
        verdict = await call(client, "check_success", {})
        tool_calls += 1
        if video:
            await call(client, "record", {"action": "stop"})
            tool_calls += 1
        if verdict["success"]:
            return {
                "benchmark": benchmark,
                "task": task,
                "success": True,
                "tries": tries,
                "tool_calls": tool_calls,
                "steps": verdict["succeeded_at_step"],
                "output_dir": output_dir,
            }
    return {
        "benchmark": benchmark,
        "task": task,
        "success": False,
        "tries": tries,
        "tool_calls": tool_calls,
        "steps": None,
        "output_dir": output_dir,
    }


async def solve_over_stdio(
    benchmark: str, task: str, *, seed: int = 0, out: Path = Path("runs"), video: bool = True
) -> dict[str, Any]:
    async with Client(serve_command(benchmark, task, seed, out)) as client:
        return await solve(client, benchmark, task, video=video)
