"""The task-agnostic goal client: reset's structured goal to skill calls, and LIBERO solved through the
skill tier on init states nothing was tuned on (the library was tuned on 0 and reported on 1-3)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from mcp.client import Client

from faea.server.mcp.server import build_server
from faea.server.session.session import ServerConfig
from faea.skills import NoSkillError
from faea.skills.goal_client import skill_calls, solve_goal
from faea.skills.mcp_tools import McpTools


def opening(predicates: list[list[str]], instruction: str = "", drawer_open: bool = False) -> dict[str, Any]:
    cube = {"size": [0.02, 0.02, 0.02], "center": [0, 0, 0]}
    joint = {"of": "cabinet_1", "type": "slide", "range": [-0.16, 0.0], "open": [None, -0.1], "closed": [-0.005, None]}
    return {
        "instruction": instruction,
        "action": {"position_low": [-0.4, -0.4, 0.9], "position_high": [0.2, 0.4, 1.4]},
        "geometry": {
            "objects": {"bowl_1": cube, "plate_1": cube},
            "regions": {"cabinet_1_top_region": {"size": [0.1, 0.1, 0.05], "joints": ["cabinet_1_top"]}},
            "joints": {"cabinet_1_top": joint},
        },
        "goal": {"predicates": predicates},
        "state": {"hand_pos": [0, 0, 1.2], "cabinet_1_top_qpos": -0.15 if drawer_open else 0.0},
    }


def test_each_predicate_becomes_its_skill_calls_in_the_goals_order():
    calls = skill_calls(opening([["On", "bowl_1", "plate_1"], ["TurnOn", "stove_1"], ["Close", "cabinet_1"]]))
    assert [(tool, arguments) for _, tool, arguments in calls] == [
        ("turn_on", {"fixture": "stove_1"}),
        ("pick", {"object": "bowl_1"}),
        ("place", {"object": "bowl_1", "target": "plate_1", "relation": "on"}),
        ("close", {"fixture": "cabinet_1"}),
    ]


def test_a_closed_container_is_opened_first_once_and_counted_as_its_own_predicate():
    calls = skill_calls(opening([["In", "bowl_1", "cabinet_1_top_region"]]))
    assert [(label, tool) for label, tool, _ in calls] == [
        ("['Open', 'cabinet_1_top_region']", "open"),
        ("['In', 'bowl_1', 'cabinet_1_top_region']", "pick"),
        ("['In', 'bowl_1', 'cabinet_1_top_region']", "place"),
    ]
    already = skill_calls(opening([["In", "bowl_1", "cabinet_1_top_region"]], drawer_open=True))
    assert [tool for _, tool, _ in already] == ["pick", "place"]
    opened = skill_calls(opening([["Open", "cabinet_1_top_region"], ["In", "bowl_1", "cabinet_1_top_region"]]))
    assert [tool for _, tool, _ in opened] == ["open", "pick", "place"]


def test_push_where_the_instruction_says_push_and_no_skill_for_an_unknown_predicate():
    pushed = skill_calls(opening([["On", "plate_1", "cabinet_1_top_region"]], "push the plate to the front", True))
    assert [tool for _, tool, _ in pushed] == ["push"]
    with pytest.raises(NoSkillError, match=r"no skill tool brings about the goal \['Stack', 'bowl_1'\]"):
        skill_calls(opening([["Stack", "bowl_1"]]))


@pytest.mark.anyio
@pytest.mark.parametrize(
    ("task", "init_state"),
    [("libero_goal/7", 6), ("libero_goal/4", 7), ("libero_spatial/3", 6), ("libero_10/0", 6)],
)
async def test_the_goal_client_solves_libero_in_at_most_two_calls_per_predicate(
    tmp_path: Path, task: str, init_state: int
):
    config = ServerConfig(benchmark="libero", task=task, seed=init_state, out_root=tmp_path, tools="skills")
    async with Client(build_server(config)) as client:
        run = await solve_goal(McpTools(client))
    assert run.success and run.tries == 1, run.failures
    per_predicate = run.calls_per_predicate(1)
    assert per_predicate and max(per_predicate.values()) <= 2, per_predicate
