"""Grasp and lift rules of the scripted agent (skills/grasping.py, clearing.py) on
hand-built LIBERO worlds, with no simulator: a can too wide to hold across is held on a chord, and an
object under an open drawer is lifted out from under it before it goes up; a bowl held by its thin rim
is held though the fingers read closed."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from faea.skills.clearing import UNDER_RISE, way_out
from faea.skills.constants import CLOSED, HELD_RISE_FULL_LIFT
from faea.skills.grasping import CHORD_GAP, PAD_HALF, held, plan_grasp
from faea.skills.pick_place import Pick
from faea.skills.world import World
from tests.skills.test_strategy_rules import libero_world

BASE = np.array([-0.66, 0.0])  # the robot base the action frame of `libero_world` states


def round_world(size: list[float], rpy: list[float]) -> World:
    """One object at (0, 0.1) on the table (0.9 m), e.g. an enlarged can standing (its own y axis up)."""
    state = {"thing_1_pos": [0.0, 0.1, 0.9 + size[1] if rpy[0] else 0.9], "thing_1_rpy": rpy}
    return libero_world(state, {"objects": {"thing_1": {"size": size, "center": [0.0, 0.0, 0.0]}}})


def test_a_can_too_wide_to_hold_across_is_held_on_a_chord_off_its_centre():
    world = round_world([0.047, 0.057, 0.047], [90.0, 0.0, 0.0])  # 9.4 cm across, 11.4 cm tall
    grasp = plan_grasp(world, "thing_1")
    center = world.box("thing_1").center
    toward = (BASE - center[:2]) / np.linalg.norm(BASE - center[:2])
    offset = grasp.point[:2] - center[:2]
    assert not grasp.rim
    assert abs(float(np.dot(grasp.closing[:2], toward))) == pytest.approx(1.0, abs=1e-6)  # closes toward the robot
    chord_half = np.sqrt(0.047**2 - (CHORD_GAP / 2) ** 2)
    assert abs(float(np.dot(offset, toward))) < 1e-6  # off the centre across the closing line only
    assert float(np.linalg.norm(offset)) == pytest.approx(chord_half + PAD_HALF, abs=1e-6)
    second = plan_grasp(world, "thing_1", attempt=1)  # a retry takes the chord on the other side
    assert float(np.dot(second.point[:2] - center[:2], offset)) < 0


@pytest.mark.parametrize(
    ("size", "why"),
    [([0.047, 0.02, 0.047], "low and open, like a bowl: held on its rim"), ([0.07, 0.057, 0.047], "not round")],
)
def test_only_a_tall_round_object_gets_a_chord_grasp(size: list[float], why: str):
    world = round_world(size, [90.0, 0.0, 0.0])
    assert plan_grasp(world, "thing_1").rim, why


def drawer_world(bowl_at: list[float], tall_neighbour: list[float] | None = None) -> World:
    """A cabinet's top drawer pulled out along +y over the table: the region inside it (20 x 15 cm,
    floor at 1.06 m) now ends at y -0.02 and its handle at y 0.013; a bowl (10.8 cm, 5 cm tall) stands
    at `bowl_at`; a wine bottle (16 cm tall) at `tall_neighbour`."""
    geometry: dict[str, Any] = {
        "objects": {"bowl_1": {"size": [0.054, 0.054, 0.025], "center": [0.0, 0.0, 0.027]}},
        "joints": {
            "cabinet_1_top_level": {
                "of": "cabinet_1", "type": "slide", "range": [-0.16, 0.01], "open": [None, -0.14],
                "closed": [0.0, None], "axis": [0.0, -1.0, 0.0], "handle_pos": [0.04, -0.136, 1.09],
                "open_direction": [0.0, 1.0, 0.0],
            }
        },
        "regions": {"cabinet_1_top_region": {"size": [0.102, 0.076, 0.03], "joints": ["cabinet_1_top_level"]}},
    }  # fmt: skip
    state = {
        "bowl_1_pos": [*bowl_at, 0.898], "bowl_1_rpy": [0.0, 0.0, 0.0],
        "cabinet_1_top_level_qpos": 0.0, "cabinet_1_top_region_pos": [0.036, -0.245, 1.091],
    }  # fmt: skip
    if tall_neighbour is not None:
        geometry["objects"]["bottle_1"] = {"size": [0.021, 0.022, 0.078], "center": [0.0, 0.0, 0.08]}
        state.update({"bottle_1_pos": [*tall_neighbour, 0.9], "bottle_1_rpy": [0.0, 0.0, 0.0]})
    world = libero_world(state, geometry)
    world.update(
        {**world.state, "cabinet_1_top_level_qpos": -0.149, "cabinet_1_top_region_pos": [0.036, -0.096, 1.091]}
    )
    return world


def test_a_bowl_under_an_open_drawer_slides_out_from_under_it_the_shortest_free_way():
    way = way_out(drawer_world([-0.08, 0.014]), "bowl_1")
    assert way is not None
    # Out along -x (6 cm past the drawer's side at x -0.086) is shorter than along +y (past its handle).
    assert way[0] < -0.05 and way[1] == 0.0


def test_a_tall_neighbour_in_the_way_out_sends_the_bowl_the_other_way():
    way = way_out(drawer_world([-0.08, 0.014], tall_neighbour=[-0.2, 0.0]), "bowl_1")
    assert way is not None and way[0] == 0.0 and way[1] > 0.05


def test_a_bowl_clear_of_the_drawer_is_lifted_straight_up():
    assert way_out(drawer_world([-0.25, 0.2]), "bowl_1") is None


def test_the_pick_of_a_bowl_under_a_drawer_rises_a_little_slides_out_then_lifts():
    world = drawer_world([-0.08, 0.014])
    pick = Pick("bowl_1")
    pick.next_move(world)
    assert pick.grasp is not None
    world.update({**world.state, "hand_pos": pick.grasp.point.tolist()})  # down at the grasp point
    close = pick.next_move(world)
    assert close is not None and close[0].gripper == CLOSED
    rise, slide, lift = (np.asarray(m.target) for m in close[1:])
    start = pick.grasp.point
    assert rise[2] == pytest.approx(start[2] + UNDER_RISE, abs=1e-3) and np.allclose(rise[:2], start[:2], atol=1e-3)
    assert slide[2] == pytest.approx(rise[2], abs=1e-3) and slide[0] < start[0] - 0.05
    assert lift[2] > rise[2] + 0.05 and np.allclose(lift[:2], slide[:2], atol=1e-3)


BOWL = {"objects": {"bowl_1": {"size": [0.054, 0.054, 0.025], "center": [0.0, 0.0, 0.027]}}}


@pytest.mark.parametrize(
    "bowl_z, gripper, held_now",
    [
        (1.26, 0.003, True),  # closed to one resolution over empty on its rim, 36 cm up with the hand: held
        (1.26, 0.03, True),  # across something thicker: held
        (0.92, 0.003, False),  # closed on nothing, the bowl 2 cm up (nudged, not lifted): not held
        (0.92, 0.03, True),  # ... the fingers on something, 2 cm up: held
        (0.90, 0.03, False),  # where it rested: not held, whatever the fingers read
    ],
)
def test_a_bowl_held_by_its_thin_rim_is_held_though_the_fingers_read_closed(
    bowl_z: float, gripper: float, held_now: bool
):
    """A bowl's rim is thinner than the margin over the fingers' closed-empty reading: the fingers read
    closed, yet the bowl went up with the hand; a small rise with fingers closed stays a miss."""
    rested = libero_world({"bowl_1_pos": [-0.1, 0.08, 0.9], "bowl_1_rpy": [0.0, 0.0, 90.0]}, BOWL)
    rested_top = rested.box("bowl_1").top
    hand_z = bowl_z + 0.06
    lifted = libero_world(
        {"bowl_1_pos": [-0.1, 0.08, bowl_z], "bowl_1_rpy": [15.0, 0.0, 90.0], "hand_pos": [-0.14, 0.08, hand_z]}
        | {"gripper_opening": gripper},
        BOWL,
        gripper_closed_empty=0.002,
    )
    assert held(lifted, "bowl_1", rested_top, HELD_RISE_FULL_LIFT) is held_now
