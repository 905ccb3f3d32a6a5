"""A part on a horizontal hinge (a lock's latch on a door's face, a lever) turned round its axis to a goal
point (`faea.skills.jointed`), on hand-built worlds: the fingers follow the circle, not the chord, set
against the side the part leaves from, and clear of the face the part is mounted on."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from faea.contract.skills import FailureReason
from faea.skills.jointed import SWING_LEAD, SWING_PIECE, SWING_WAYPOINT, Swing
from faea.skills.lessons import Lessons
from faea.skills.library import build
from faea.skills.world import World
from tests.skills.worlds import world

# MetaWorld-like: a position-only hand over a table at z 0, the robot base at the origin, facing +y.
TABLE = {"position_low": [-0.5, 0.35, 0.05], "position_high": [0.5, 0.9, 0.4], "base_position": [0.0, 0.0, 0.0]}
ANCHOR = np.array([-0.1, 0.72, 0.21])  # the hinge, its axis along y: the latch sits on a face that looks at the robot
RADIUS = 0.09
LATCH = {"size": [0.05, 0.02, 0.01], "center": [-0.045, 0.0, 0.0], "graspable": False}  # 2 cm thick across its swing


def latch_world(axis: list[float], point: np.ndarray, goal: np.ndarray, hand: list[float] | None = None) -> World:
    """A latch whose point is at `point`, turning about `axis` through `ANCHOR`, to go to `goal`."""
    geometry: dict[str, Any] = {
        "objects": {"object": LATCH},
        "regions": {"goal": {"radius": 0.02}},
        "joints": {
            "object_joint": {"of": "object", "type": "hinge", "unit": "rad", "range": [0.0, 1.57], "axis": axis,
                             "anchor": ANCHOR.tolist(), "handle_pos": point.tolist()}
        },
    }  # fmt: skip
    state = {"hand_pos": hand or [0.0, 0.6, 0.2], "gripper_opening": 1.0, "object_pos": point.tolist(),
             "goal_pos": goal.tolist(), "object_joint_qpos": 0.0}  # fmt: skip
    return world({**TABLE, "max_episode_steps": 500}, geometry, state, goal=[("At", "object", "goal")])


def on_circle(angle_deg: float) -> np.ndarray:
    """The latch's point turned `angle_deg` about +y from pointing along +x (positive: down, toward -z)."""
    angle = np.radians(angle_deg)
    return ANCHOR + RADIUS * np.array([np.cos(angle), 0.0, -np.sin(angle)])


def push_latch(w: World) -> Any:
    return build(w, "push", {"object": "object", "target": "goal"}, Lessons())


def test_a_latch_on_a_horizontal_hinge_is_turned_round_its_axis_not_pushed_along_the_chord():
    w = latch_world([0.0, 1.0, 0.0], on_circle(0.0), on_circle(90.0))
    skill = push_latch(w)
    assert isinstance(skill, Swing)
    chain = skill.next_move(w)
    assert chain is not None
    # The approach presses down from above (the way round starts downward), then the fingers go round.
    waypoints = int(np.ceil((SWING_PIECE + SWING_LEAD) / SWING_WAYPOINT))
    contact = np.array(chain[-waypoints - 1].target)
    assert contact[2] > on_circle(0.0)[2]  # above the latch's point: it leaves downward
    assert contact[1] == pytest.approx(ANCHOR[1] - 0.02, abs=1e-6)  # its half-width off the face, toward the robot
    turned = [np.array(s.target) for s in chain[-waypoints:]]
    distances = [float(np.linalg.norm((p - ANCHOR)[[0, 2]])) for p in [contact, *turned]]
    assert max(distances) - min(distances) < 1e-6  # every waypoint on one circle about the axis
    angles = [np.degrees(np.arctan2(-(p - ANCHOR)[2], (p - ANCHOR)[0])) for p in [contact, *turned]]
    assert all(b > a for a, b in itertools.pairwise(angles))  # round toward the goal, one way
    assert angles[-1] - angles[0] == pytest.approx(np.degrees(SWING_PIECE + SWING_LEAD), abs=1e-6)


def test_a_turn_short_of_a_piece_goes_only_that_far_and_the_lead():
    w = latch_world([0.0, 1.0, 0.0], on_circle(70.0), on_circle(90.0), hand=[-0.03, 0.7, 0.14])
    chain = push_latch(w).next_move(w)
    assert chain is not None
    waypoints = int(np.ceil((np.radians(20.0) + SWING_LEAD) / SWING_WAYPOINT))
    first, last = np.array(chain[-waypoints - 1].target), np.array(chain[-1].target)
    swept = np.degrees(
        np.arctan2(-(last - ANCHOR)[2], (last - ANCHOR)[0]) - np.arctan2(-(first - ANCHOR)[2], (first - ANCHOR)[0])
    )
    assert swept == pytest.approx(20.0 + np.degrees(SWING_LEAD), abs=1e-6)  # 20° to go and the lead, not a piece


def test_a_latch_whose_goal_is_the_other_way_round_turns_the_other_way():
    w = latch_world([0.0, 1.0, 0.0], on_circle(90.0), on_circle(0.0))  # unlock: from pointing down back up
    chain = push_latch(w).next_move(w)
    assert chain is not None
    ends = [np.array(s.target) for s in chain[-3:]]
    angles = [np.degrees(np.arctan2(-(p - ANCHOR)[2], (p - ANCHOR)[0])) for p in ends]
    assert angles[0] > angles[1] > angles[2]


def test_the_point_at_its_goal_ends_the_swing_and_spent_pieces_fail_it():
    done = latch_world([0.0, 1.0, 0.0], on_circle(0.0), on_circle(0.0) + np.array([0.0, 0.0, -0.004]))
    assert push_latch(done).next_move(done) is None
    stuck = latch_world([0.0, 1.0, 0.0], on_circle(0.0), on_circle(90.0))
    skill = push_latch(stuck)
    for _ in range(skill.pieces):
        assert skill.next_move(stuck) is not None  # the point never moves in this world
    assert skill.next_move(stuck) is None
    assert skill.failed is not None and skill.failed.reason is FailureReason.OFF_TARGET


def test_a_part_on_an_upright_hinge_or_without_a_joint_is_not_swung():
    upright = latch_world([0.0, 0.0, 1.0], on_circle(0.0), on_circle(0.0) + np.array([0.0, -0.08, 0.0]))
    assert not isinstance(push_latch(upright), Swing)  # a door or a dial turns in the table's plane: pushed
    unlisted = latch_world([0.0, 1.0, 0.0], on_circle(0.0), on_circle(90.0))
    unlisted.geometry = unlisted.geometry.model_copy(update={"joints": None})
    assert not isinstance(push_latch(unlisted), Swing)  # no hinge listed: nothing says where its axis is
