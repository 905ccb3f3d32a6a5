"""`tools/list` over stdio: faea's server against the MCP SDK's floor, measured in one run.

Three servers, each behind the same stdio client, taking turns: a bare `MCPServer` with one trivial
tool; a bare `MCPServer` with faea's five primitives registered as faea registers them (their
descriptions and input and output schemas), no lifespan, no middleware; and `faea serve`. The second is
the SDK's floor for these tools: what faea's own code adds is the third less the second.

    python bench/tools_list_floor.py [--repeats 300] [--rounds 2]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import anyio
from mcp import StdioServerParameters
from mcp.client import Client
from mcp.client.stdio import get_default_environment

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.agent_config import serve_args
from faea.launcher.scripted import server_parameters


def serve_bare(kind: str) -> None:
    """The bare server: `one` trivial tool, or faea's `five` primitives."""
    from mcp.server.mcpserver import MCPServer

    app = MCPServer("bare", log_level="WARNING")
    if kind == "one":

        @app.tool()
        def ping() -> str:
            """Answer pong."""
            return "pong"

    else:
        from faea.server.mcp.server import register
        from faea.server.mcp.tools import PRIMITIVES

        register(app, PRIMITIVES, [])
    app.run("stdio")


async def _median_ms(params: StdioServerParameters, repeats: int) -> tuple[float, int]:
    async with Client(params) as client:
        for _ in range(20):  # warm
            listed = await client.list_tools()
        samples = []
        for _ in range(repeats):
            started = time.perf_counter()
            await client.list_tools()
            samples.append(time.perf_counter() - started)
    size = len(json.dumps([tool.model_dump(mode="json", exclude_none=True) for tool in listed.tools]))
    return round(statistics.median(samples) * 1000, 3), size


async def main(repeats: int, rounds: int) -> dict:
    bare = [sys.executable, str(Path(__file__).resolve())]
    with tempfile.TemporaryDirectory() as out:
        servers = {
            "bare_one_tool": StdioServerParameters(command=bare[0], args=[bare[1], "--serve", "one"], env=get_default_environment()),
            "bare_faea_tools": StdioServerParameters(command=bare[0], args=[bare[1], "--serve", "five"], env=get_default_environment()),
            "faea_serve": server_parameters(serve_args("fake", "reach", out=Path(out), agent="bench")),
        }  # fmt: skip
        medians: dict[str, list[float]] = {name: [] for name in servers}
        sizes: dict[str, int] = {}
        for _ in range(rounds):
            for name, params in servers.items():
                ms, sizes[name] = await _median_ms(params, repeats)
                medians[name].append(ms)
    summary = {"repeats": repeats, "rounds": rounds, "median_ms_by_round": medians, "listing_chars": sizes}
    for name in servers:
        print(f"{name:16s} tools/list {' / '.join(f'{ms:.2f}' for ms in medians[name])} ms  ({sizes[name]} chars)")
    save("tools_list_floor", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--serve", choices=["one", "five"], help=argparse.SUPPRESS)  # the bare servers' own run
    args = parser.parse_args()
    if args.serve:
        serve_bare(args.serve)
    else:
        anyio.run(main, args.repeats, args.rounds)
