"""The skill-based scripted agent (ManiSkill3, robosuite) through the MCP tools, one task per skill;
every success replays; a deliberately bad first grasp is corrected by reflection on the next try."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.skills import NoSkillError, TryReport, covers
from faea.skills.agent import play_try, solve
from faea.skills.goals import GoalStrategy
from faea.skills.grasping import plan_grasp
from faea.skills.lessons import Lessons
from faea.skills.library import Sequence, build
from faea.skills.mcp_tools import McpTools
from faea.skills.plan import plan
from faea.skills.world import World
from tests.conftest import import_or_skip, session_dir
from tests.skills.worlds import world as built_world

pytestmark = pytest.mark.anyio


async def _solved_and_replayed(client_factory, tmp_path: Path, benchmark: str, task: str, seed: int) -> dict:
    async with client_factory(benchmark=benchmark, task=task, seed=seed) as client:
        report = await solve(client, benchmark, task, video=False)
    assert report["success"], report
    assert (await replay(load_episode(session_dir(tmp_path) / "episode.json")))["success"]
    return report


@pytest.mark.parametrize(
    ("task", "seed"),
    [
        ("StackCube-v1", 2),  # grab, carry onto another object, let go
        ("LiftPegUpright-v1", 1),  # stand a bar up: loose grip, tilt about the closing axis
        ("PegInsertionSide-v1", 3),  # insert with orientation alignment, closed loop on the measured peg
    ],
)
async def test_maniskill_skills_through_the_tools(client_factory, tmp_path: Path, task: str, seed: int):
    import_or_skip("mani_skill", "ManiSkill is an extra: pip install faea[maniskill]")
    report = await _solved_and_replayed(client_factory, tmp_path, "maniskill", task, seed)
    assert report["tries"] == 1 and report["steps"] <= {"PegInsertionSide-v1": 100}.get(task, 50), report


@pytest.mark.parametrize("task", ["NutAssemblySquare", "Door", "Wipe"])
async def test_robosuite_skills_through_the_tools(client_factory, tmp_path: Path, task: str):
    """A ring onto its post by the handle; a latched door; wiping the markings (geometry.markers)."""
    import_or_skip("robosuite", "robosuite is an extra: pip install faea[robosuite]")
    report = await _solved_and_replayed(client_factory, tmp_path, "robosuite", task, 0)
    assert report["tries"] == 1, report


async def test_a_bad_first_grasp_is_corrected_on_the_next_try(client_factory, tmp_path: Path):
    """The first try grasps 6 cm beside the cube (a planted lesson); the fingers close on nothing, the
    try fails, and the grab reflects: it closed beside the object, so the next try grasps by the rule."""
    import_or_skip("mani_skill", "ManiSkill is an extra: pip install faea[maniskill]")
    strategy = GoalStrategy("PickCube-v1", Lessons(grasp_along=0.06))
    reports: list[TryReport] = []
    async with client_factory(benchmark="maniskill", task="PickCube-v1", seed=1) as client:
        tools = McpTools(client)
        previous = None
        for attempt in (1, 2):
            previous, _ = await play_try(tools, strategy, attempt, previous)
            reports.append(previous)
            if previous.success:
                break
    assert [r.success for r in reports] == [False, True], reports
    assert "could not grasp cube" in reports[0].reason
    assert strategy.lessons.grasp_along == 0.0 and any("closed beside cube" in n for n in strategy.lessons.notes)
    folder = session_dir(tmp_path)
    assert json.loads((folder / "meta.json").read_text())["tries_to_success"] == 2
    assert (await replay(load_episode(folder / "episode.json")))["success"]


TABLETOP = {
    "position_low": [-0.3, -0.45, 0.01],
    "position_high": [0.24, 0.45, 0.6],
    "orientation_control": True,
    "closing_axis": [0.0, 1.0, 0.0],
    "max_episode_steps": 50,
}


def tabletop(state: dict[str, Any], objects: dict[str, Any], goal: Any, **geometry: Any) -> World:
    hand = {"hand_pos": [0.0, 0.0, 0.18], "hand_rpy": [180.0, 0.0, 0.0], "gripper_opening": 0.08}
    return built_world(TABLETOP, {"objects": objects, **geometry}, {**hand, **state}, goal=goal)


CUBE = {"size": [0.02, 0.02, 0.02], "center": [0, 0, 0]}
TWO_CUBES = {
    "cubeB_pos": [0.1, 0.1, 0.02],
    "cubeB_rpy": [0, 0, 0],
    "cubeA_pos": [0.0, 0.0, 0.02],
    "cubeA_rpy": [0, 0, 0],
}


def test_skills_are_chosen_from_the_goal_and_the_step_budget_not_the_words_or_the_task_id():
    stack = tabletop(TWO_CUBES, {"cubeB": CUBE, "cubeA": CUBE}, [("On", "cubeA", "cubeB")])
    assert [c.call.tool for c in plan(stack)] == ["pick", "place"]
    assert type(build(stack, "pick", {"object": "cubeA"}, Lessons())).__name__ == "Grab"  # 50 steps: the direct grab
    goal = {"goal_pos": [0.3, 0.0, 0.001], "cube_pos": [0.0, 0.0, 0.02], "cube_rpy": [0, 0, 0]}
    regions = {"goal": {"radius": 0.1, "reachable": False}}
    push = tabletop(goal, {"cube": CUBE}, [("At", "cube", "goal")], regions=regions)
    assert [c.call.tool for c in plan(push)] == ["push"], "a goal beyond the hand's reach: pushed there"
    ball = tabletop(
        {"ball_pos": [0.0, 0.0, 0.035], "goal_pos": [0.9, 0.0, 0.001]},
        {"ball": {"size": [0.035, 0.035, 0.035]}},
        [("At", "ball", "goal")],
        regions={"goal": {"radius": 0.1, "reachable": False}},
    )
    strike = build(ball, "push", {"object": "ball", "target": "goal"}, Lessons())
    assert type(strike).__name__ == "Strike", "a ball is struck so that it rolls on to a target beyond the reach"
    peg = {"size": [0.12, 0.025, 0.025]}
    poke = tabletop(
        {"cube_pos": [0.3, 0.0, 0.02], "peg_pos": [0.0, -0.1, 0.025], "goal_pos": [0.4, 0.0, 0.001]},
        {"cube": {**CUBE, "graspable": False}, "peg": peg},
        [("At", "cube", "goal")],
        regions={"goal": {"radius": 0.05, "reachable": False}},
    )
    tool = build(poke, "push", {"object": "cube", "target": "goal"}, Lessons())
    assert isinstance(tool, Sequence) and [type(s).__name__ for s in tool.skills] == ["Grab", "ToolPush"]


def test_a_goal_the_vocabulary_cannot_state_names_why_and_the_way_out():
    unstated = built_world(TABLETOP, {}, {"hand_pos": [0.0, 0.0, 0.18]}, goal={"unstated": "no joints are described"})
    with pytest.raises(NoSkillError, match=r"no joints are described.*ANTHROPIC_API_KEY"):
        GoalStrategy("TurnFaucet-v1").start(unstated.opening, 1, None)
    robosuite = ["Lift", "Stack", "PickPlace", "PickPlaceCan", "NutAssembly", "NutAssemblyRound", "Door", "Wipe"]
    assert all(covers("robosuite", task) for task in robosuite) and covers("maniskill", "PickCube-v1")


def test_a_grasp_keeps_its_open_fingers_off_a_neighbour():
    """A cube with another right beside it along one side: the fingers close across the other side."""
    cube = {"size": [0.02, 0.02, 0.02], "center": [0, 0, 0]}
    state = {
        "cubeA_pos": [0.0, 0.0, 0.02],
        "cubeA_rpy": [0, 0, 0],
        "cubeB_pos": [0.0, 0.05, 0.02],
        "cubeB_rpy": [0, 0, 0],
    }
    world = tabletop(state, {"cubeA": cube, "cubeB": cube}, [("Lift", "cubeA")])
    yaw = plan_grasp(world, "cubeA").yaw
    closing = np.radians(yaw + world.closing_offset)  # the fingers travel along this direction
    assert abs(np.sin(closing)) < 0.1, yaw  # along x, not toward cube B (along y)
