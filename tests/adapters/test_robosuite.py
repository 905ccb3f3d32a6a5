"""The robosuite adapter: Panda tasks behind the shared action, reaching accuracy, goals in state."""

from __future__ import annotations

import numpy as np
import pytest

from faea.adapters.base import Action, UnknownTaskError
from faea.adapters.registry import get_benchmark


@pytest.fixture(scope="module")
def robosuite():
    return get_benchmark("robosuite")


def test_unknown_task_lists_valid_ids(robosuite):
    with pytest.raises(UnknownTaskError, match="valid tasks: Lift, Stack, PickPlace"):
        robosuite.make("TwoArmLift")


def test_hand_reaches_an_unobstructed_target_within_millimetres(robosuite):
    adapter = robosuite.make("Lift")
    try:
        for offset in ([0.08, -0.05, 0.06], [0.15, 0.1, 0.0], [0.0, 0.0, 0.1]):
            adapter.reset(0)
            target = adapter.hand_position() + offset
            for _ in range(40):
                adapter.apply(Action(tuple(target), -1.0))
            assert np.linalg.norm(adapter.hand_position() - target) < 0.003, offset
        assert adapter.success() is False
    finally:
        adapter.close()


def test_state_holds_objects_and_where_they_go(robosuite):
    adapter = robosuite.make("PickPlaceCan")
    try:
        state = adapter.state()
        assert {"hand_pos", "gripper_opening", "Can_pos", "Can_rpy", "Can_goal_pos"} <= set(state)
        assert not any("_to_" in k for k in state)
    finally:
        adapter.close()


def test_wipe_has_no_gripper(robosuite):
    adapter = robosuite.make("Wipe")
    try:
        assert "gripper_opening" not in adapter.state()
        assert adapter.action_spec.has_gripper is False
        assert "gripper command is ignored" in adapter.action_spec.describe()["gripper"]
    finally:
        adapter.close()


def test_every_object_pick_place_can_start_from_lies_in_the_workspace(robosuite):
    # Objects drop anywhere in the left bin; a cereal box and a bread at its far side once lay 3-6 cm
    # outside the workspace, and every grasp of them stopped at its edge.
    from faea.adapters.base import outside_workspace

    adapter = robosuite.make("PickPlace")
    try:
        for seed in range(12):
            adapter.reset(seed)
            state = adapter.state()
            names = [f.removesuffix("_goal_pos") for f in state if f.endswith("_goal_pos")]
            outside = [n for n in names if outside_workspace(adapter.action_spec, state[f"{n}_pos"], slack=0.0)]
            assert not outside, f"seed {seed}: {outside} outside the workspace"
        goal = adapter.scene()["goal"]
        assert [p["name"] for p in goal["predicates"]] == ["In"] * 4
    finally:
        adapter.close()
