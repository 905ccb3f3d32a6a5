"""The scripted agent over stdio: `faea serve` started as a subprocess, the agent (`faea.skills.agent`)
its MCP client, exactly as an agent host would connect."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from faea.agent_config import serve_args
from faea.skills.agent import MAX_TRIES, solve


def server_parameters(argv: list[str]) -> StdioServerParameters:
    """How the MCP client starts `faea serve`: the SDK's safe environment, plus our PYTHONPATH.

    The SDK passes a server only a few variables (HOME, PATH, ...); a PYTHONPATH that points the
    client at a source tree must reach the server too, or it serves another checkout's code.
    """
    from mcp.client.stdio import get_default_environment

    command, *args = argv
    env = get_default_environment()
    if os.environ.get("PYTHONPATH"):
        env["PYTHONPATH"] = os.environ["PYTHONPATH"]
    return StdioServerParameters(command=command, args=args, env=env)


async def solve_over_stdio(
    benchmark: str,
    task: str,
    *,
    seed: int = 0,
    out: Path = Path("runs"),
    session_dir: Path | None = None,
    video: bool = True,
    tools: str = "primitives",
    max_tries: int | None = None,
    **serve: Any,
) -> dict[str, Any]:
    """The scripted agent on one task, `faea serve` its stdio server (`tools`: the server's tool tier,
    which the agent then plans over), writing its session into `session_dir` (default: a folder of its
    own under `out`); `max_tries` limits the server's resets (the agent stops when none are left)."""
    tier = tools if tools != "primitives" else None
    where = {"session_dir": session_dir} if session_dir is not None else {"out": out}
    argv = serve_args(benchmark, task, seed=seed, agent="scripted", tools=tier, max_tries=max_tries, **where, **serve)
    async with Client(server_parameters(argv)) as client:
        return await solve(client, benchmark, task, video=video, tier=tools, max_tries=max_tries or MAX_TRIES)
