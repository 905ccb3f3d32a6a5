"""What the MCP stdio path costs over calling the adapter directly, measured in one run.

* `step` with max_steps=20 over MCP stdio vs 20 direct adapter steps (goal: <= 1.10x), and the server's
  own share of it (the call log's duration; goal <= 1.03x), also as the median added to each call over
  the direct segment run beside it
* the protocol floor: a `tools/list` round trip on the same session (no simulator involved)
* `get_obs` round-trip median over stdio (goal: <= 3 ms) and its size in characters/4 (goal: <= 120)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import anyio
from mcp.client import Client

sys.path.insert(0, str(Path(__file__).parent))
from common import median_ms, save, timed

from faea.adapters.base import Action
from faea.adapters.registry import get_benchmark
from faea.agent_config import serve_args
from faea.launcher.scripted import server_parameters

SEGMENT = 20


def _target(i: int, hand) -> tuple[float, float, float]:
    offset = 0.05 if i % 2 else -0.05
    return (float(hand[0]) + offset, float(hand[1]), float(hand[2]))


async def measure(task: str, repeats: int) -> dict:
    """Interleave a direct segment and an MCP segment, so both see the same machine load."""
    adapter = get_benchmark("metaworld").make(task)
    direct, segments = [], []
    with tempfile.TemporaryDirectory() as out:
        async with Client(server_parameters(serve_args("metaworld", task, out=Path(out), agent="bench"))) as client:
            for i in range(repeats):
                if i % 20 == 0:  # stay inside the 500-step episode on both sides
                    adapter.reset(0)
                    hand = json.loads((await client.call_tool("reset", {})).content[0].text)["state"]["hand_pos"]
                target = _target(i, adapter.hand_position())
                started = time.perf_counter()
                for _ in range(SEGMENT):
                    adapter.apply(Action(target, -1.0))
                adapter.state()  # the MCP step returns the state too
                direct.append(time.perf_counter() - started)

                target = _target(i, hand)
                started = time.perf_counter()
                result = await client.call_tool("step", {"target": list(target), "gripper": -1, "max_steps": SEGMENT})
                segments.append(time.perf_counter() - started)
                hand = json.loads(result.content[0].text)["state"]["hand_pos"]
            obs_text = (await client.call_tool("get_obs", {})).content[0].text
            obs_samples = await timed(lambda: client.call_tool("get_obs", {}), repeats)
            ping_samples = await timed(client.list_tools, repeats)
        (log,) = Path(out).glob("*/tool_calls.jsonl")
        calls = [json.loads(line) for line in log.read_text().splitlines()]
        server_steps = [c["duration_ms"] / 1000 for c in calls if c["tool"] == "step"]
    adapter.close()
    return {
        "direct": direct,
        "segments": segments,
        "obs_samples": obs_samples,
        "obs_text": obs_text,
        "ping_samples": ping_samples,
        "server_steps": server_steps,
    }


async def main(task: str, repeats: int) -> dict:
    mcp = await measure(task, repeats)
    direct = mcp["direct"]
    ratio = median_ms(mcp["segments"]) / median_ms(direct)
    # Each MCP step beside the direct segment run just before it: the load drifts less within a pair
    # than between medians taken over the whole run.
    added = [server - own for server, own in zip(mcp["server_steps"], direct, strict=True)]
    summary = {
        "task": task,
        "repeats": repeats,
        "direct_20_steps_median_ms": median_ms(direct),
        "mcp_step20_median_ms": median_ms(mcp["segments"]),
        "step20_ratio": round(ratio, 3),
        "server_side_step20_median_ms": median_ms(mcp["server_steps"]),
        "server_side_ratio": round(median_ms(mcp["server_steps"]) / median_ms(direct), 3),
        "server_side_added_median_ms": median_ms(added),
        "server_side_paired_ratio": round(1 + median_ms(added) / median_ms(direct), 3),
        "get_obs_median_ms": median_ms(mcp["obs_samples"]),
        "mcp_list_tools_median_ms": median_ms(mcp["ping_samples"]),
        "get_obs_chars": len(mcp["obs_text"]),
        "get_obs_tokens_est": round(len(mcp["obs_text"]) / 4, 1),
        "get_obs_example": mcp["obs_text"],
    }
    print(
        f"step(max_steps={SEGMENT}) over MCP stdio: {summary['mcp_step20_median_ms']} ms median vs "
        f"{summary['direct_20_steps_median_ms']} ms for {SEGMENT} direct adapter steps -> ratio {summary['step20_ratio']} "
        f"(goal <= 1.10)\n  of which inside the server (tool call, worker IPC, 20 steps): {summary['server_side_step20_median_ms']} ms "
        f"-> ratio {summary['server_side_ratio']}; paired with the direct segment beside it, "
        f"{summary['server_side_added_median_ms']} ms added -> ratio {summary['server_side_paired_ratio']} (goal <= 1.03); the rest is the MCP SDK's stdio transport\nget_obs round trip: {summary['get_obs_median_ms']} ms median (goal <= 3 ms); "
        f"{summary['get_obs_chars']} chars = {summary['get_obs_tokens_est']} tokens (goal <= 120)\n"
        f"floor: tools/list (SDK only, no simulator) on the same stdio session takes {summary['mcp_list_tools_median_ms']} ms"
    )
    save("stdio_overhead", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="pick-place-v3")
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    anyio.run(main, args.task, args.repeats)
