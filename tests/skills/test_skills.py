"""The scripted agent's skills, one LIBERO task each, through the MCP tools; every success replays.

Tasks at init state 0 (what the skills were tuned on: these tests check that each skill still
works end to end, not how well it generalises; `bench/oracle_coverage.py` measures that on
held-out init states).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from faea.contract import ResetResult
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.skills import NoSkillError
from faea.skills.agent import solve
from faea.skills.goals import GoalStrategy
from faea.skills.lessons import Lessons
from faea.skills.plan import plan
from faea.skills.world import World
from tests.conftest import call_ok, session_dir

pytestmark = pytest.mark.anyio

SKILLS = {
    # task: what it exercises
    "libero_spatial/0": "rim grasp of a bowl, place on a plate",
    "libero_goal/0": "open a drawer: a pitched grasp of its handle, pulled along the slide",
    "libero_90/21": "turn a stove's knob on; grasp a pan by its handle; turn the hand to keep it reachable",
    "libero_10/3": "place in an open drawer, then push it closed with the hand tilted",
    "libero_10/8": "two objects on one region, spread over it",
    "libero_10/5": "a book turned along a caddy's slot, measured over it and centred by its body before going in",
}


@pytest.mark.parametrize("task", list(SKILLS))
async def test_skill_solves_its_task_and_replays(client_factory, tmp_path: Path, task: str):
    async with client_factory(benchmark="libero", task=task) as client:
        report = await solve(client, "libero", task, video=False)
    assert report["success"], f"{SKILLS[task]}: {report}"
    episode = load_episode(session_dir(tmp_path) / "episode.json")
    assert (await replay(episode))["success"]


async def test_a_bad_first_grasp_is_corrected_on_the_second_try(client_factory, tmp_path: Path):
    # The first try believes the can's grasp point is 6 cm off (a wrong lesson): the fingers close
    # on air. Reflection reads why, drops the correction and plans a fresh grasp.
    task, can = "libero_object/0", "alphabet_soup_1"
    lessons = Lessons(grasp_offset={can: np.array([0.06, 0.0])})
    strategy = GoalStrategy(task, lessons=lessons)
    async with client_factory(benchmark="libero", task=task) as client:
        report = await solve(client, "libero", task, video=False, strategy=strategy)
    assert report["success"] and report["tries"] == 2, report
    assert f"could not grasp {can}" in report["failed_tries"][0]
    assert any("grasp of alphabet_soup_1 missed" in note for note in report["lessons"])
    assert can not in lessons.grasp_offset
    assert (await replay(load_episode(session_dir(tmp_path) / "episode.json")))["success"]


async def test_a_goal_the_vocabulary_cannot_state_is_no_plan_and_says_why(client_factory):
    async with client_factory(benchmark="libero", task="libero_object/0") as client:
        opening = await call_ok(client, "reset")
    opening["goal"] = {"unstated": "the task's check is not in the vocabulary"}
    with pytest.raises(NoSkillError, match=r"the task's check is not in the vocabulary.*ANTHROPIC_API_KEY"):
        plan(World(ResetResult.model_validate(opening)))
