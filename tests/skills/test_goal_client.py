"""The task-agnostic goal client: reset's structured goal to skill calls, and LIBERO solved through the
skill tier on init states nothing was tuned on (the library was tuned on 0 and reported on 1-3)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from mcp.client import Client

from faea.server.mcp.server import build_server
from faea.server.session.session import ServerConfig
from faea.skills.goal_client import solve_goal
from faea.skills.mcp_tools import McpTools
from faea.skills.plan import plan
from faea.skills.world import World
from tests.skills.worlds import world


def opening(predicates: list[tuple[Any, ...]], drawer_open: bool = False, graspable: bool = True) -> World:
    cube = {"size": [0.02, 0.02, 0.02], "center": [0, 0, 0]}
    joint = {"of": "cabinet_1", "type": "slide", "range": [-0.16, 0.0], "open": [None, -0.1], "closed": [-0.005, None]}
    knob = {"of": "stove_1", "type": "hinge", "on": [0.5, None], "off": [None, 0.0]}
    geometry = {
        "objects": {"bowl_1": cube, "plate_1": {**cube, **({} if graspable else {"graspable": False})}},
        "regions": {"cabinet_1_top_region": {"size": [0.1, 0.1, 0.05], "joints": ["cabinet_1_top"]}},
        "joints": {"cabinet_1_top": joint, "stove_1_knob": knob},
    }
    state = {"hand_pos": [0, 0, 1.2], "cabinet_1_top_qpos": -0.15 if drawer_open else 0.0, "stove_1_knob_qpos": 0.0}
    action = {"position_low": [-0.4, -0.4, 0.9], "position_high": [0.2, 0.4, 1.4]}
    return world(action, geometry, state, goal=predicates)


def calls_for(w: World) -> list[tuple[str, str, dict[str, Any]]]:
    return [(c.predicate, c.call.tool, c.call.arguments) for c in plan(w)]


def test_each_predicate_becomes_its_skill_calls_in_the_goals_order():
    calls = calls_for(opening([("On", "bowl_1", "plate_1"), ("TurnOn", "stove_1"), ("Close", "cabinet_1")]))
    assert [(tool, arguments) for _, tool, arguments in calls] == [
        ("turn_on", {"fixture": "stove_1"}),
        ("pick", {"object": "bowl_1"}),
        ("place", {"object": "bowl_1", "target": "plate_1", "relation": "on"}),
        ("close", {"fixture": "cabinet_1"}),
    ]


def test_a_closed_container_is_opened_first_once_and_counted_as_its_own_predicate():
    calls = calls_for(opening([("In", "bowl_1", "cabinet_1_top_region")]))
    assert [(label, tool) for label, tool, _ in calls] == [
        ("Open(cabinet_1_top_region)", "open"),
        ("In(bowl_1, cabinet_1_top_region)", "pick"),
        ("In(bowl_1, cabinet_1_top_region)", "place"),
    ]
    already = calls_for(opening([("In", "bowl_1", "cabinet_1_top_region")], drawer_open=True))
    assert [tool for _, tool, _ in already] == ["pick", "place"]
    opened = calls_for(opening([("Open", "cabinet_1_top_region"), ("In", "bowl_1", "cabinet_1_top_region")]))
    assert [tool for _, tool, _ in opened] == ["open", "pick", "place"]


def test_an_object_the_geometry_marks_not_graspable_is_pushed_and_a_held_tool_is_not_picked_twice():
    pushed = calls_for(opening([("On", "plate_1", "cabinet_1_top_region")], drawer_open=True, graspable=False))
    assert [tool for _, tool, _ in pushed] == ["push"]
    held = calls_for(opening([("Holding", "bowl_1"), ("Inserted", "bowl_1", "plate_1")]))
    assert [tool for _, tool, _ in held] == ["pick", "insert"], "the tool picked for Holding is still in the hand"


@pytest.mark.anyio
@pytest.mark.parametrize(
    ("benchmark", "task", "seed"),
    [
        ("libero", "libero_goal/7", 6),  # a knob
        ("libero", "libero_10/0", 6),  # two objects into one basket
        ("maniskill", "StackPyramid-v1", 11),  # beside, then on both
        ("robosuite", "Door", 11),  # a latch turned before the hinge
        ("metaworld", "button-press-topdown-v3", 11),  # a button a joint holds up, pressed down
    ],
)
async def test_the_goal_client_solves_each_benchmark_in_at_most_two_calls_per_predicate(
    tmp_path: Path, benchmark: str, task: str, seed: int
):
    """Seeds and init states nothing was tuned on (LIBERO 6, the rest 11)."""
    if benchmark == "maniskill":
        from tests.adapters.test_maniskill import require_maniskill

        require_maniskill()
    config = ServerConfig(benchmark=benchmark, task=task, seed=seed, out_root=tmp_path, tools="skills")
    async with Client(build_server(config)) as client:
        run = await solve_goal(McpTools(client))
    assert run.success and run.tries == 1, run.failures
    per_predicate = run.calls_per_predicate(1)
    assert per_predicate and max(per_predicate.values()) <= 2, per_predicate
