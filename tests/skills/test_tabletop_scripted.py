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
from faea.skills.handling import plan_grasp
from faea.skills.lessons import Lessons
from faea.skills.mcp_tools import McpTools
from faea.skills.tabletop import TabletopStrategy, kind_of, plan, things
from faea.skills.world import World
from tests.conftest import import_or_skip, session_dir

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
    strategy = TabletopStrategy("PickCube-v1", Lessons(grasp_along=0.06))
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


def _opening(instruction: str, state: dict[str, Any], objects: dict[str, Any], success: str = "") -> dict[str, Any]:
    action = {
        "position_low": [-0.3, -0.45, 0.01],
        "position_high": [0.24, 0.45, 0.6],
        "orientation_control": True,
        "closing_axis": [0.0, 1.0, 0.0],
    }
    return {
        "instruction": instruction,
        "action": action,
        "geometry": {"objects": objects},
        "goal": {"success": success},
        "state": {"hand_pos": [0.0, 0.0, 0.18], "hand_rpy": [180.0, 0.0, 0.0], **state},
    }


def test_skills_are_chosen_from_the_instruction_not_the_task_id():
    assert kind_of("push the cube into the goal region in front of it") == "push"
    assert kind_of("pull the cube back into the goal region behind it") == "push"
    assert kind_of("push the ball so that it rolls into the goal region") == "strike"
    assert kind_of("grasp the peg and use it to poke the cube into the goal region") == "tool-push"
    assert kind_of("pick up the charger and plug it into the receptacle") == "insert"
    assert kind_of("fit the square nut onto the square peg") == "fit"
    assert kind_of("turn the faucet handle to the target angle") is None
    cube = {"size": [0.02, 0.02, 0.02], "center": [0, 0, 0]}
    opening = _opening(
        "pick up cube A and stack it on top of cube B",
        {"cubeB_pos": [0.1, 0.1, 0.02], "cubeB_rpy": [0, 0, 0], "cubeA_pos": [0.0, 0.0, 0.02], "cubeA_rpy": [0, 0, 0]},
        {"cubeB": cube, "cubeA": cube},
    )
    assert things(World(opening)) == ["cubeA", "cubeB"]  # named first first, whatever the state's order
    assert [type(s).__name__ for s in plan(World(opening), Lessons())] == ["Grab", "Carry"]


def test_a_task_without_a_skill_names_its_goal_and_the_way_out():
    opening = _opening("turn the faucet handle to the target angle", {"handle_qpos": 0.1}, {}, "the handle turned")
    with pytest.raises(NoSkillError, match=r"no scripted skill for 'turn the faucet.*ANTHROPIC_API_KEY"):
        TabletopStrategy("TurnFaucet-v1").start(opening, 1, None)
    from faea.adapters.registry import get_benchmark

    def covered(benchmark: str, task: str) -> bool:
        instruction = next(t.instruction for t in get_benchmark(benchmark).tasks() if t.id == task)
        return covers(benchmark, task, instruction)

    assert not covered("maniskill", "TurnFaucet-v1") and not covered("maniskill", "PullCubeTool-v1")
    offline = ["PickCube-v1", "PushCube-v1", "PullCube-v1", "LiftPegUpright-v1", "StackCube-v1", "PokeCube-v1"]
    offline += ["RollBall-v1", "PlaceSphere-v1", "StackPyramid-v1", "PegInsertionSide-v1", "PlugCharger-v1"]
    assert all(covered("maniskill", task) for task in offline)
    robosuite = ["Lift", "Stack", "PickPlace", "PickPlaceCan", "NutAssembly", "NutAssemblyRound", "Door", "Wipe"]
    assert all(covered("robosuite", task) for task in robosuite)


def test_a_grasp_keeps_its_open_fingers_off_a_neighbour():
    """A cube with another right beside it along one side: the fingers close across the other side."""
    cube = {"size": [0.02, 0.02, 0.02], "center": [0, 0, 0]}
    state = {
        "cubeA_pos": [0.0, 0.0, 0.02],
        "cubeA_rpy": [0, 0, 0],
        "cubeB_pos": [0.0, 0.05, 0.02],
        "cubeB_rpy": [0, 0, 0],
    }
    world = World(_opening("pick up cube A", state, {"cubeA": cube, "cubeB": cube}))
    yaw = plan_grasp(world, "cubeA").yaw
    closing = np.radians(yaw + world.closing_offset)  # the fingers travel along this direction
    assert abs(np.sin(closing)) < 0.1, yaw  # along x, not toward cube B (along y)
