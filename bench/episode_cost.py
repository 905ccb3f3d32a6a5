"""What keeping every try's episode costs, before and after, measured in one run.

Keeping every try (``episodes/try-N.json``, docs/layouts.md) costs in two places; each is measured
against the code without it, interleaved call by call so that both share the machine's load:

* the worker: after every reset and step call it hashes the simulator's whole state
  (`faea.server.child.state_digest`). Measured in process, on `Simulation` itself: the same step calls
  with the digest and with it replaced by nothing;
* the session: after every call it rewrites the try's episode (actions, outcome, digest, final state)
  and meta.json's ``tries``. Measured through the MCP tools on two sessions of the same task (real
  worker processes): one as shipped, one whose folder writes only what it wrote before (episode.json
  when a try succeeds). Reported: time per step call, and disk per try.

* the rewrite itself as a try grows: the episode of a try of N actions written as after its N-th call,
  its actions encoded once each as they came (`EncodedActions`, as shipped) against encoded whole
  every time (the code before), interleaved (`--lengths`).

Goals: within noise of before (a digest is well under a millisecond next to a step call of tens of
control steps; a try's file is a few kilobytes); a rewrite that does not grow with the try.

    .venv/bin/python bench/episode_cost.py [--benchmarks metaworld libero] [--calls 30] [--steps 20]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from contextlib import AsyncExitStack
from pathlib import Path
from typing import Any

import anyio
from mcp.client import Client

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.adapters.base import ActionSpec
from faea.adapters.driver import Segment
from faea.server import protocol
from faea.server.atomic import write_text
from faea.server.child import simulation
from faea.server.child.state_digest import state_digest
from faea.server.files import write_json
from faea.server.mcp.server import build_server
from faea.server.session.episode import try_record
from faea.server.session.folder import SessionFolder, success_episode
from faea.server.session.registry import LOCAL_SESSION, SessionRegistry
from faea.server.session.session import ServerConfig
from faea.server.session.try_file import EncodedActions, episode_text

TASKS = {"metaworld": "pick-place-v3", "libero": "libero_object/0", "robosuite": "Lift", "maniskill": "PickCube-v1"}


def _targets(hand: list[float], calls: int) -> list[list[float]]:
    """A back-and-forth of the hand around where it starts: the same calls for every variant."""
    return [
        [hand[0] + (0.05 if i % 2 else -0.05), hand[1], hand[2] + (0.03 if i % 4 < 2 else -0.03)] for i in range(calls)
    ]


def worker_side(benchmark: str, calls: int, steps: int) -> dict[str, Any]:
    """`Simulation.handle(Step)` with the state digest and without it, interleaved; and the digest alone."""
    sim = simulation.Simulation.start(protocol.Start(benchmark, TASKS[benchmark]))
    try:
        reset = sim.handle(protocol.Reset(3))
        limit = sim.adapter.action_spec.max_episode_steps
        real = simulation.state_digest
        seconds: dict[str, list[float]] = {"before": [], "after": []}
        used = 0
        for i, target in enumerate(_targets(reset.state["hand_pos"], calls)):
            for variant in ("before", "after") if i % 2 else ("after", "before"):
                if used + steps > limit:
                    sim.handle(protocol.Reset(3))
                    used = 0
                simulation.state_digest = real if variant == "after" else (lambda _: ("", "sim_state"))
                request = protocol.Step(
                    (Segment(target=list(target), gripper=-1.0, max_steps=steps),), steps_left=limit - used
                )
                began = time.perf_counter()
                sim.handle(request)
                seconds[variant].append(time.perf_counter() - began)
                used += steps
        simulation.state_digest = real
        alone = []
        for _ in range(50):
            began = time.perf_counter()
            state_digest(sim.adapter)
            alone.append(time.perf_counter() - began)
    finally:
        simulation.state_digest = real
        sim.close()
    total = {k: sum(v) for k, v in seconds.items()}
    return {
        "median_step_call_ms": {k: round(statistics.median(v) * 1000, 3) for k, v in seconds.items()},
        "digest_ms": round(statistics.median(alone) * 1000, 3),
        "after_over_before": round(total["after"] / total["before"], 3),
    }


def _as_before(folder: SessionFolder) -> None:
    """The folder writes what it wrote before every try was kept: episode.json when a try succeeds."""

    def save_success_only(current: Any, context: Any, succeeded: bool = False) -> None:
        if succeeded:
            folder.save_episode(success_episode(current, context))

    folder.save_try = save_success_only  # type: ignore[method-assign]


async def _call(client: Client, tool: str, **arguments: Any) -> dict[str, Any]:
    result = await client.call_tool(tool, arguments)
    assert not result.is_error, result.content[0].text
    return json.loads(result.content[0].text)


async def session_side(benchmark: str, calls: int, steps: int) -> dict[str, Any]:
    """Two sessions through the MCP tools, the same calls interleaved: as before, and as shipped."""
    with tempfile.TemporaryDirectory() as scratch:
        return await _sessions(Path(scratch), benchmark, calls, steps)


async def _sessions(scratch: Path, benchmark: str, calls: int, steps: int) -> dict[str, Any]:
    async with AsyncExitStack() as stack:
        clients, folders = {}, {}
        for variant in ("before", "after"):
            out = scratch / variant
            config = ServerConfig(benchmark=benchmark, task=TASKS[benchmark], out_root=out)
            registry = SessionRegistry(config, max_sessions=1, idle_timeout=None)
            clients[variant] = await stack.enter_async_context(Client(build_server(config, registry=registry)))
            session = await registry.get(LOCAL_SESSION)
            if variant == "before":
                _as_before(session.folder)
            folders[variant] = session.folder.path
        openings = {v: await _call(c, "reset", seed=3) for v, c in clients.items()}
        limit = openings["after"]["action"]["max_episode_steps"]
        seconds: dict[str, list[float]] = {"before": [], "after": []}
        used, tries = 0, 1
        for i, target in enumerate(_targets(openings["after"]["state"]["hand_pos"], calls)):
            if used + steps > limit:
                for client in clients.values():
                    await _call(client, "reset", seed=3)
                used, tries = 0, tries + 1
            for variant in ("before", "after") if i % 2 else ("after", "before"):
                began = time.perf_counter()
                await _call(clients[variant], "step", target=target, gripper=-1, max_steps=steps)
                seconds[variant].append(time.perf_counter() - began)
            used += steps
        finals = {v: await _call(c, "get_obs") for v, c in clients.items()}
    # The sessions ended with the stack: their files are final now.
    episodes = sorted((folders["after"] / "episodes").glob("try-*.json"))
    sizes = [p.stat().st_size for p in episodes]
    total = {k: sum(v) for k, v in seconds.items()}
    return {
        "median_step_call_ms": {k: round(statistics.median(v) * 1000, 2) for k, v in seconds.items()},
        "after_over_before": round(total["after"] / total["before"], 3),
        "tries": tries,
        "episode_bytes_per_try": round(statistics.mean(sizes)) if sizes else 0,
        "episode_bytes_per_step_call": round(sum(sizes) / calls, 1),
        "meta_json_bytes": {v: (folders[v] / "meta.json").stat().st_size for v in folders},
        "files_before": sorted(str(p.relative_to(folders["before"])) for p in folders["before"].rglob("*.json")),
        "same_final_state": finals["before"] == finals["after"],
    }


def rewrite_side(lengths: list[int], repeats: int = 40) -> dict[str, Any]:
    """The try's episode rewritten after its N-th call: actions encoded as they came, or whole again."""
    spec = ActionSpec(
        frame="bench", control_hz=80.0, max_episode_steps=100_000, position_low=(0, 0, 0), position_high=(1, 1, 1)
    )
    action = {"target": [0.1234, 0.5678, 0.2345], "gripper": -1.0, "steps": 20}
    rows: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "try-1.json"
        for n in lengths:
            actions = [dict(action) for _ in range(n)]
            state = {"try": 1, "seed": 0, "outcome": "running", "ended_by": None, "success_step": None,
                     "final_success": False, "settle_steps": 0, "actions": actions, "state_digest": "0" * 64,
                     "state_digest_of": "sim_state", "final_state": {"hand_pos": [0.1, 0.2, 0.3]}}  # fmt: skip
            seconds: dict[str, list[float]] = {"whole": [], "as_they_came": []}
            for i in range(repeats):
                for variant in ("whole", "as_they_came") if i % 2 else ("as_they_came", "whole"):
                    encoded = EncodedActions()
                    encoded.extend(actions[:-1])  # what the try's earlier calls encoded
                    began = time.perf_counter()
                    if variant == "whole":
                        write_json(path, try_record(benchmark="b", task="t", spec=spec, try_state=state), indent=None)
                    else:
                        encoded.extend(actions)  # this call's action, the only one encoded now
                        episode = try_record(benchmark="b", task="t", spec=spec, try_state=state, digest=encoded.digest)
                        write_text(path, episode_text(episode, encoded))
                    seconds[variant].append(time.perf_counter() - began)
            medians = {k: statistics.median(v) * 1000 for k, v in seconds.items()}
            rows[str(n)] = {**{f"{k}_ms": round(v, 3) for k, v in medians.items()},
                            "as_they_came_over_whole": round(medians["as_they_came"] / medians["whole"], 3)}  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmarks", nargs="+", default=["metaworld", "libero"], choices=list(TASKS))
    parser.add_argument("--calls", type=int, default=30, help="step calls per variant")
    parser.add_argument("--steps", type=int, default=20, help="control steps per step call")
    parser.add_argument("--lengths", nargs="+", type=int, default=[10, 100, 500], help="actions in the try")
    args = parser.parse_args()
    report: dict[str, Any] = {"calls": args.calls, "control_steps_per_call": args.steps, "benchmarks": {}}
    report["rewrite_by_try_length"] = rewrite_side(args.lengths)
    print(json.dumps({"rewrite_by_try_length": report["rewrite_by_try_length"]}, indent=2), flush=True)
    for benchmark in args.benchmarks:
        row = {
            "worker": worker_side(benchmark, args.calls, args.steps),
            "session": anyio.run(session_side, benchmark, args.calls, args.steps),
        }
        report["benchmarks"][benchmark] = row
        print(json.dumps({benchmark: row}, indent=2), flush=True)
    print(f"saved {save('episode_cost', report)}")


if __name__ == "__main__":
    main()
