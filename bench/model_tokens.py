"""Model input per solved pick-and-place through the real Claude Code CLI, offline: waypoints vs one call per segment.

The CLI (bundled with claude-agent-sdk) runs `faea run`'s code path against a local fake Messages
API whose "model" plays a fixed plan on the fake pick-place task: above the cube, down, close,
lift, over the goal, down. Played as one `step` per segment, or as one `step` with waypoints.
Every request resends the whole conversation, so the sum of the request bodies the fake API
receives is what a model would read; reported in characters and tokens (characters / 4), and
the API's own count of requests. Goal (tool contract v2): waypoints need <= 50 % of the input.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.agent_config import AgentSettings
from faea.launcher.offline.messages import TOOL_PREFIX, FakeMessagesAPI, RecordingProxy, ScriptedModel, offline_env
from faea.launcher.run import RunRequest, run_task


def plan(state: dict[str, Any]) -> list[dict[str, Any]]:
    """The segments of a top-down pick-and-place of the fake's cube."""
    cube, goal = state["cube_pos"], state["goal_pos"]
    high = 0.1
    return [
        {"target": [cube[0], cube[1], high], "gripper": -1, "max_steps": 60, "tolerance": 0.003},
        {"target": cube, "gripper": -1, "max_steps": 60, "tolerance": 0.002},
        {"target": cube, "gripper": 1, "max_steps": 2},
        {"target": [cube[0], cube[1], high], "gripper": 1, "max_steps": 60, "tolerance": 0.003},
        {"target": [goal[0], goal[1], high], "gripper": 1, "max_steps": 60, "tolerance": 0.003},
        {"target": goal, "gripper": 1, "max_steps": 60, "tolerance": 0.002},
    ]


class PlanModel(ScriptedModel):
    """Reset, then the plan (one call per segment, or all of it in one call), check_success, done."""

    def __init__(self, waypoints: bool) -> None:
        super().__init__("fake", "pick-place")
        self.waypoints = waypoints
        self.request_chars = 0
        self._pending: list[dict[str, Any]] = []

    def reply(self, body: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        self.request_chars += len(json.dumps(body))
        self.requests.append(body)
        tool, result, _ = self._last_tool_result(body["messages"])
        if tool is None:
            return self._use("reset", {})
        if tool == "reset":
            segments = plan(json.loads(result)["state"])
            if self.waypoints:
                return self._use("step", {**segments[0], "waypoints": segments[1:]})
            self._pending = segments[1:]
            return self._use("step", segments[0])
        if tool == "step" and self._pending and not json.loads(result).get("success"):
            return self._use("step", self._pending.pop(0))
        if tool == "step":
            return self._use("check_success", {})
        return [{"type": "text", "text": "Done."}], "end_turn"


async def run(waypoints: bool, scratch: Path) -> dict[str, Any]:
    model = PlanModel(waypoints)
    with FakeMessagesAPI(model) as api, RecordingProxy() as proxy:
        env = offline_env(scratch / "home", api, proxy)
        request = RunRequest("fake", "pick-place", agent="claude", settings=AgentSettings(model="plan", env=env))
        meta = await run_task(request, scratch / "task", on_notice=lambda _: None)
    calls = [u["name"].removeprefix(TOOL_PREFIX) for u in model.tool_uses]
    return {
        "mode": "waypoints" if waypoints else "one call per segment",
        "solved": bool(meta["success"]),
        "requests": len(model.requests),
        "tool_calls": calls,
        "input_chars": model.request_chars,
        "input_tokens_est": round(model.request_chars / 4),
    }


async def main() -> dict[str, Any]:
    rows = []
    for waypoints in (False, True):
        with tempfile.TemporaryDirectory() as scratch:
            rows.append(await run(waypoints, Path(scratch)))
        print(
            f"{rows[-1]['mode']:22s} solved={rows[-1]['solved']} requests={rows[-1]['requests']} "
            f"input ~{rows[-1]['input_tokens_est']} tokens ({rows[-1]['input_chars']} chars)",
            flush=True,
        )
    ratio = rows[1]["input_chars"] / rows[0]["input_chars"]
    print(f"waypoints / per-segment model input: {ratio:.2f} (goal <= 0.50)")
    summary = {"rows": rows, "ratio_waypoints_over_segments": round(ratio, 3)}
    save("model_tokens", summary)
    return summary


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__).parse_args()
    anyio.run(main)
