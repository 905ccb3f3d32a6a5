"""One regression test per incident a skill rule was made for, each on a world built by hand (no
simulator). The rules are stated generally in the skills; each test here checks its rule in a scene
shaped like the one where it was found (the worlds of `test_strategy_rules` and `test_grasp_rules`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from faea.skills.articulation import Turn, reached
from faea.skills.clearing import UNDER_RISE, drawers_overhead, footprint, opened_footprint, overlap
from faea.skills.constants import CLOSED
from faea.skills.doors import UNLATCH_TURN, OpenDoor
from faea.skills.grasping import palm_clear, plan_grasp
from faea.skills.lessons import Lessons
from faea.skills.library import build
from faea.skills.phases import DoorPhase
from faea.skills.pick_place import Pick
from faea.skills.plan import plan
from faea.skills.pushing import DRAG_PACE, Push
from faea.skills.world import World
from tests.skills.test_grasp_rules import drawer_world as drawer_over_bowl
from tests.skills.test_strategy_rules import cheese_world, drawer_world, libero_world, stove
from tests.skills.worlds import world as built_world


def test_a_lift_from_under_an_open_drawer_does_not_meet_the_drawers_floor():
    # A bowl under the end of an opened drawer, lifted straight up, was wiped out of the fingers.
    world = drawer_over_bowl([-0.08, 0.014])
    pick = Pick("bowl_1")
    pick.next_move(world)
    assert pick.grasp is not None
    world.update({**world.state, "hand_pos": pick.grasp.point.tolist()})
    rise, slide, _ = (np.asarray(m.target) for m in pick.next_move(world)[1:])
    (area, floor, _), *_ = drawers_overhead(world)
    bowl = world.box("bowl_1")
    assert bowl.top + UNDER_RISE < floor, "the first rise stays below the drawer"
    moved = slide - rise
    low, high = footprint(world, "bowl_1")
    assert not overlap((low + moved[:2], high + moved[:2]), area), "the slide takes the bowl out from under it"


def test_a_grasp_beside_a_taller_neighbour_keeps_the_palm_off_it():
    # The palm came down on a milk carton's top beside the grasp and pushed the hand off the object.
    world = cheese_world([0.044, -0.086])
    grasp = plan_grasp(world, "cheese_1")
    centred = np.array([0.083, -0.184, grasp.point[2]])
    assert not palm_clear(world, "cheese_1", centred, grasp.closing), "at the centre the palm meets the carton"
    assert palm_clear(world, "cheese_1", grasp.point, grasp.closing)


def plate_by_cabinet() -> World:
    """A plate (13.8 cm, a 1.8 cm rim) whose push toward the goal would start where a cabinet stands."""
    geometry = {
        "objects": {
            "plate_1": {"size": [0.069, 0.069, 0.009], "center": [0.001, 0.0, 0.007]},
            "cabinet_1": {"size": [0.127, 0.111, 0.109], "center": [0.004, 0.001, 0.114], "pos": [0.04, -0.234, 0.905],
                          "rpy": [0.0, 0.0, 180.0]},
        }
    }  # fmt: skip
    return libero_world({"plate_1_pos": [0.052, -0.028, 0.902], "plate_1_rpy": [0.0, 0.0, 90.0]}, geometry, "push it")


GOAL = np.array([-0.05, 0.21, 0.895])


def test_a_drag_does_not_ride_over_the_rim_of_the_plate_it_pushes():
    # Pressed on its top and dragged at full speed, the fingers rode over the rim, moving the plate ~1 cm.
    world = plate_by_cabinet()
    move = Push("plate_1", lambda w: GOAL).next_move(world)
    assert move is not None
    press, *drag = (np.asarray(m.target) for m in move[2:-1])
    assert press[2] < world.box("plate_1").top, "the fingers press inside the rim, below its top"
    steps = np.linalg.norm(np.diff(np.array([press, *drag])[:, :2], axis=0), axis=1)
    assert len(drag) > 1 and np.all(steps <= DRAG_PACE + 1e-9), "the drag goes a few centimetres a waypoint"


def test_a_drag_does_not_press_the_palm_into_the_fixture_behind_the_plate():
    # At the reset yaw the palm's long side came down on the cabinet beside the plate.
    world = plate_by_cabinet()
    move = Push("plate_1", lambda w: GOAL).next_move(world)
    assert move is not None
    press, orientation = np.asarray(move[2].target), move[2].orientation
    assert orientation is not None
    at_reset = world.closing_direction(world.reset_yaw)
    assert not palm_clear(world, "plate_1", press, at_reset), "at the reset yaw the palm meets the cabinet"
    assert palm_clear(world, "plate_1", press, world.closing_direction(orientation[2]))


@pytest.mark.parametrize(("reading", "open_"), [(-0.141, True), (-0.14, False), (-0.139, False)])
def test_a_drawer_reading_a_rounding_step_past_its_open_bound_counts_as_open(reading: float, open_: bool):
    # Open below -0.14 m: a reading of -0.141 is open however it was rounded; -0.14 itself may not be.
    assert reached(drawer_world(reading), "cabinet_1_top_level", "open") is open_


def test_a_knob_reading_its_off_bound_is_still_turned_off():
    # Off is [-0.005, 0] (strictly below 0 in the check): a knob that reads 0 may be a hair past it.
    state, geometry = stove(0.0, [1.0, 0.0, 0.0])
    world = libero_world(state, geometry, "turn off the stove")
    assert not reached(world, "stove_1_button", "off")
    grip = Turn("stove_1_button", "off").next_move(world)
    assert grip is not None and grip[-1].gripper == CLOSED


def test_a_latched_lever_is_turned_past_its_latch_and_short_of_its_stop():
    # The lever turns down through a quarter turn to its stop; the latch frees by 75°.
    assert math.radians(75.0) < UNLATCH_TURN < math.radians(90.0)
    action = {"position_low": [-0.5, -0.5, 0.8], "position_high": [0.5, 0.5, 1.5], "orientation_control": True}
    state = {"hand_pos": [0.0, 0.0, 1.1], "hand_rpy": [180.0, 0.0, 0.0], "handle_qpos": 0.3,
             "handle_pos": [0.1, 0.0, 1.0], "hinge_qpos": 0.0}  # fmt: skip
    door = OpenDoor("hinge", "handle", phase=DoorPhase.TURN, shaft=np.array([0.1, 0.1, 1.0]),
                    lever=np.array([0.0, -1.0, 0.0]))  # fmt: skip
    door.normal, door.radius = np.array([-1.0, 0.0, 0.0]), 0.1
    move = door.next_move(built_world(action, state=state))
    assert move is not None
    last = np.asarray(move[-1].target)
    assert last == pytest.approx(door.arc(UNLATCH_TURN, 0.01), abs=1e-6), "the last waypoint is at the unlatch turn"


def drawer_over(bowl_at: list[float]) -> World:
    """A cabinet's closed top drawer (open below -0.14 m, pulled out along +y) and a bowl on the table at
    `bowl_at`; the goal puts the bowl in the drawer."""
    drawer = {
        "of": "cabinet_1", "type": "slide", "range": [-0.16, 0.01], "open": [None, -0.14], "closed": [0.0, None],
        "axis": [0.0, -1.0, 0.0], "handle_pos": [0.04, -0.136, 1.09], "open_direction": [0.0, 1.0, 0.0],
    }  # fmt: skip
    geometry = {
        "objects": {"bowl_1": {"size": [0.054, 0.054, 0.025], "center": [0.0, 0.0, 0.027]}},
        "joints": {"cabinet_1_top_level": drawer},
        "regions": {"cabinet_1_top_region": {"size": [0.102, 0.076, 0.03], "joints": ["cabinet_1_top_level"]}},
    }  # fmt: skip
    state = {
        "bowl_1_pos": [*bowl_at, 0.898], "bowl_1_rpy": [0.0, 0.0, 0.0],
        "cabinet_1_top_level_qpos": 0.0, "cabinet_1_top_region_pos": [0.036, -0.245, 1.091],
    }  # fmt: skip
    return libero_world(state, geometry, goal=[("In", "bowl_1", "cabinet_1_top_region")])


def test_what_a_drawer_will_open_over_is_pushed_clear_before_the_drawer_opens():
    # A bowl deep under where the opened drawer would reach could no longer be grasped: the hand cannot
    # get down between the drawer's floor and the bowl's rim.
    under = drawer_over([0.04, -0.08])
    assert [(c.call.tool, c.call.arguments.get("relation")) for c in plan(under)] == [
        ("place", "aside"), ("open", None), ("pick", None), ("place", "in"),
    ]  # fmt: skip
    aside = build(
        under, "place", {"object": "bowl_1", "target": "cabinet_1_top_region", "relation": "aside"}, Lessons()
    )
    assert isinstance(aside, Push), "not in the hand: pushed along the table to the nearest free spot"
    (low, high), _ = opened_footprint(under, "cabinet_1_top_region")
    moved = aside.where(under) - (under.box("bowl_1").center - under.pos("bowl_1"))
    box_low, box_high = moved[:2] - 0.054, moved[:2] + 0.054
    assert not (np.all(box_low < high) and np.all(low < box_high)), "it ends clear of the opened drawer"
    # One at the drawer's end is still lifted out from under it after the drawer opens.
    beside = drawer_over([0.04, 0.1])
    assert [c.call.tool for c in plan(beside)] == ["open", "pick", "place"]
