"""The real Claude Code CLI, offline, with the skill tier: a generic fake model (it knows no task, it reads
reset's goal) solves a LIBERO goal task and a MetaWorld task with the skill tools and with the five
primitives; the skill tier takes fewer requests and less model input (bench/skill_tier.py measures the
ratios over each benchmark)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from faea.agent_config import AgentSettings
from faea.launcher.offline.messages import TOOL_PREFIX, FakeMessagesAPI, GoalModel, RecordingProxy, offline_env
from faea.launcher.run import RunRequest, run_task
from faea.server.replay import replay
from faea.server.session.episode import load_episode

pytestmark = pytest.mark.anyio
TASK, INIT_STATE = "libero_goal/0", 4  # open the middle drawer: one skill call, a dozen primitive steps


async def solve_with(
    tier: str, scratch: Path, benchmark: str = "libero", task: str = TASK, seed: int = INIT_STATE
) -> tuple[dict[str, Any], GoalModel, list[str]]:
    model = GoalModel(tier)
    with FakeMessagesAPI(model) as api, RecordingProxy() as proxy:
        settings = AgentSettings(model="goal-fake", env=offline_env(scratch / "home", api, proxy), tools=tier)
        meta = await run_task(RunRequest(benchmark, task, seed, agent="claude", settings=settings), scratch / "run")
    assert proxy.attempts == [], "nothing left the machine"
    offered = [
        t["name"].removeprefix(TOOL_PREFIX) for t in model.requests[0]["tools"] if t["name"].startswith(TOOL_PREFIX)
    ]
    return meta, model, offered


async def test_a_generic_model_solves_a_libero_goal_with_skills_in_fewer_requests_than_with_primitives(tmp_path: Path):
    skills, skill_model, offered = await solve_with("skills", tmp_path / "skills")
    primitives, primitive_model, offered_primitives = await solve_with("primitives", tmp_path / "primitives")
    assert skills["success"] and primitives["success"]
    assert {"pick", "place", "open", "turn_on"} <= set(offered) and "open" not in offered_primitives
    used = [u["name"].removeprefix(TOOL_PREFIX) for u in skill_model.tool_uses]
    assert used == ["reset", "open", "check_success"]
    assert len(skill_model.requests) < len(primitive_model.requests)
    assert skill_model.request_chars < primitive_model.request_chars
    server_log = [
        json.loads(line)
        for line in (tmp_path / "skills" / "run" / "server" / "tool_calls.jsonl").read_text().splitlines()
    ]
    (opened,) = [c for c in server_log if c["tool"] == "open"]
    assert json.loads(opened["result"])["outcome"] == "done"
    episode = load_episode(tmp_path / "skills" / "run" / "server" / "episode.json")
    assert (await replay(episode))["success"], "the skill's steps replay to the same success"


async def test_the_same_generic_model_plays_a_metaworld_goal_with_skills_in_fewer_requests(tmp_path: Path):
    # A button a joint holds up, pressed down to its goal: one skill call against a chain of steps.
    task, seed = "button-press-topdown-v3", 11
    skills, skill_model, offered = await solve_with("skills", tmp_path / "skills", "metaworld", task, seed)
    primitives, primitive_model, _ = await solve_with("primitives", tmp_path / "primitives", "metaworld", task, seed)
    assert skills["success"] and primitives["success"]
    used = [u["name"].removeprefix(TOOL_PREFIX) for u in skill_model.tool_uses]
    assert used == ["reset", "push", "check_success"] and "press" in offered
    assert len(skill_model.requests) < len(primitive_model.requests)
    assert skill_model.request_chars < primitive_model.request_chars
