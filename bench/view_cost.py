"""What the live view costs the agent's calls, measured in one run (docs/view.md).

Three sessions of the same task run the same calls, interleaved so they share the machine's load:
no view; a view nobody watches (goal: within noise of no view, nothing is rendered); a watched view
(an open event stream, frames rendered during steps; goal: at most 1.10x the total time of the calls).
The three end in the same state bit for bit (rendering never changes the simulation).

    .venv/bin/python bench/view_cost.py [--benchmark metaworld --task pick-place-v3] [--calls 40]
"""

from __future__ import annotations

import argparse
import http.client
import json
import statistics
import sys
import tempfile
import threading
import time
from contextlib import AsyncExitStack
from pathlib import Path
from typing import Any

import anyio
from mcp.client import Client

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.server.mcp.server import build_server
from faea.server.session.registry import SessionRegistry
from faea.server.session.session import ServerConfig

MODES = ("no view", "unwatched", "watched")


class Watcher:
    """An open page: the session's event stream, read (and counted) in a thread."""

    def __init__(self, url: str) -> None:
        host, port = url.removeprefix("http://").strip("/").split(":")
        self.connection = http.client.HTTPConnection(host, int(port), timeout=120)
        self.connection.request("GET", "/api/sessions/current/events")
        self.response = self.connection.getresponse()
        self.frames = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        try:
            for line in self.response:
                if line.startswith(b"data:") and json.loads(line[5:])["type"] == "frame":
                    self.frames += 1
        except (OSError, ValueError, AttributeError):
            return


async def _call(client: Client, tool: str, **arguments: Any) -> dict[str, Any]:
    result = await client.call_tool(tool, arguments)
    assert not result.is_error, result.content[0].text
    return json.loads(result.content[0].text)


async def measure(benchmark: str, task: str, calls: int, steps: int) -> dict[str, Any]:
    async with AsyncExitStack() as stack:
        clients, registries = [], []
        for mode in MODES:
            out = Path(stack.enter_context(tempfile.TemporaryDirectory()))
            port = None if mode == "no view" else 0
            config = ServerConfig(benchmark=benchmark, task=task, out_root=out, view_port=port)
            registry = SessionRegistry(config, max_sessions=1, idle_timeout=None)
            clients.append(await stack.enter_async_context(Client(build_server(config, registry=registry))))
            registries.append(registry)
        openings = [await _call(client, "reset", seed=3) for client in clients]
        hands = [opening["state"]["hand_pos"] for opening in openings]
        assert hands[0] == hands[1] == hands[2]
        per_try = max(1, openings[0]["action"]["max_episode_steps"] // steps - 1)  # within the episode limit
        watcher = await anyio.to_thread.run_sync(lambda: Watcher(registries[2].live.url))
        await anyio.sleep(0.5)
        seconds: dict[str, list[float]] = {mode: [] for mode in MODES}
        finals: list[Any] = [None] * 3
        for i in range(calls):
            if i and i % per_try == 0:
                for client in clients:
                    await _call(client, "reset", seed=3)
            offset = 0.06 if i % 2 else -0.06
            target = [hands[0][0] + offset, hands[0][1], hands[0][2] + (0.03 if i % 4 < 2 else -0.03)]
            order = range(3) if i % 2 else reversed(range(3))  # neither goes first every time
            for k in order:
                began = time.perf_counter()
                result = await _call(clients[k], "step", target=target, gripper=-1 if i % 3 else 1, max_steps=steps)
                seconds[MODES[k]].append(time.perf_counter() - began)
                finals[k] = result["state"]
        unwatched = registries[1].live.sessions
        rendered_unwatched = sum(live.frame_seq for live in unwatched.values())
    total = {mode: sum(samples) for mode, samples in seconds.items()}  # what the agent waits for, in all
    return {
        "benchmark": benchmark,
        "task": task,
        "calls": calls,
        "control_steps_per_call": steps,
        "median_call_ms": {mode: round(statistics.median(s) * 1000, 2) for mode, s in seconds.items()},
        "total_s": {mode: round(value, 3) for mode, value in total.items()},
        "unwatched_over_no_view": round(total["unwatched"] / total["no view"], 3),
        "watched_over_no_view": round(total["watched"] / total["no view"], 3),
        "frames_while_watched": watcher.frames,
        "frames_while_unwatched": rendered_unwatched,
        "same_final_state": finals[0] == finals[1] == finals[2],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmark", default="metaworld")
    parser.add_argument("--task", default="pick-place-v3")
    parser.add_argument("--calls", type=int, default=40)
    parser.add_argument("--steps", type=int, default=50, help="control steps per step call")
    args = parser.parse_args()
    report = anyio.run(measure, args.benchmark, args.task, args.calls, args.steps)
    print(json.dumps(report, indent=2))
    print(f"saved {save(f'view_cost_{args.benchmark}', report)}")


if __name__ == "__main__":
    main()
