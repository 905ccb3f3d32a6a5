"""The scripted agent's geometric rules, each on a small world built by hand (no simulator):
how a knob is gripped and turned, where a pick closes, how a round object is held, what is pushed.

The worlds are shaped like LIBERO's reset results (the Panda: fingers close along the hand's x
axis, reset yaw 90°); the numbers are plain geometry, so each test states the rule it checks.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from faea.contract.skills import FailureReason
from faea.skills import Chain
from faea.skills.articulation import MoveJoint, Turn
from faea.skills.constants import CLOSED, OPEN
from faea.skills.grasping import plan_grasp
from faea.skills.lessons import Lessons
from faea.skills.library import build
from faea.skills.phases import JointPhase
from faea.skills.pick_place import Pick, Place
from faea.skills.plan import plan
from faea.skills.pushing import DRAG_PACE, Push
from faea.skills.targets import place_target, region_room
from faea.skills.world import World, wrap
from tests.skills.worlds import world as built_world

WRIST_RANGE = 150.0  # degrees either side of the reset yaw the action description promises


LIBERO_ACTION = {
    "position_low": [-0.4, -0.4, 0.91],
    "position_high": [0.2, 0.4, 1.5],
    "orientation_control": True,
    "closing_axis": [1.0, 0.0, 0.0],
    "base_position": [-0.66, 0.0, 0.912],
}


def libero_world(
    state: dict[str, Any],
    geometry: dict[str, Any],
    instruction: str = "",
    goal: list[tuple[Any, ...]] | None = None,
    **action: Any,
) -> World:
    hand = {"hand_pos": [-0.2, 0.0, 1.17], "hand_rpy": [180.0, 0.0, 90.0], "gripper_opening": 0.08}
    return built_world({**LIBERO_ACTION, **action}, geometry, {**hand, **state}, instruction, goal)


def built(world: World, tool: str, **arguments: Any) -> Any:
    """The library's skill for one call in `world` (or the failure that says why there is none)."""
    return build(world, tool, arguments, Lessons())


def stove(qpos: float, bar: list[float]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A stove knob at the origin turned to `qpos` (off below 0 rad, on from 0.5, as LIBERO checks them)."""
    knob = {
        "of": "stove_1", "type": "hinge", "range": [-0.005, 2.1], "on": [0.5, None], "off": [None, 0.0],
        "axis": [0.0, 0.0, 1.0], "anchor": [-0.2, -0.2, 0.905], "top": 0.955, "bar": bar,
        "handle_pos": [-0.19, -0.25, 0.91],
    }  # fmt: skip
    return {"stove_1_button_qpos": qpos}, {"joints": {"stove_1_button": knob}}


def closing_direction(yaw: float) -> np.ndarray:
    """The horizontal direction the Panda's fingers close along when the hand points down at `yaw`."""
    return np.array([np.cos(np.radians(yaw)), np.sin(np.radians(yaw)), 0.0])


def test_a_knob_is_gripped_across_its_bar_and_the_whole_turn_stays_within_the_wrist_range():
    # Turned on far (1.86 rad = 107°), its bar along (-0.28, 0.96): off is a 107° clockwise turn.
    state, geometry = stove(1.86, [-0.28, 0.96, 0.0])
    world = libero_world(state, geometry, "turn off the stove")
    turn = Turn("stove_1_button", "off")
    grip = turn.next_move(world)
    assert grip is not None and grip[0].orientation is not None
    yaw = grip[0].orientation[2]
    across = abs(float(np.dot(closing_direction(yaw), [-0.28, 0.96, 0.0])))
    assert across < 0.05, f"the fingers close at yaw {yaw}, not across the bar"
    sweep = -np.degrees(1.86)
    for end in (yaw, yaw + sweep):
        assert abs(wrap(end - world.reset_yaw)) <= WRIST_RANGE, (
            f"a turn from {yaw}° by {sweep:.0f}° leaves the wrist range"
        )
    assert grip[-1].gripper == CLOSED and grip[-1].target[2] < 0.955  # closes below the top


def test_a_knob_turned_since_reset_is_gripped_across_its_bar_as_it_now_lies():
    state, geometry = stove(2.0, [1.0, 0.0, 0.0])
    world = libero_world(state, geometry, "turn off the stove")
    world.update({**world.state, "stove_1_button_qpos": 2.0 - np.pi / 2})  # a quarter-turn since reset, still on
    grip = Turn("stove_1_button", "off").next_move(world)
    assert grip is not None and grip[0].orientation is not None
    bar_now = np.array([0.0, -1.0, 0.0])  # [1, 0, 0] turned -90° about z
    assert abs(float(np.dot(closing_direction(grip[0].orientation[2]), bar_now))) < 0.05


def test_a_turn_that_stops_moving_the_knob_lets_go_and_grips_again_then_gives_up_with_the_reason():
    state, geometry = stove(1.86, [-0.28, 0.96, 0.0])
    world = libero_world(state, geometry, "turn off the stove")
    turn = Turn("stove_1_button", "off")
    moves: list[Chain] = []
    for _ in range(40):  # the knob never moves: every piece stalls
        move = turn.next_move(world)
        if move is None:
            break
        moves.append(move)
    regrips = [m for m in moves if m[0].gripper == OPEN and len(m) > 1 and m[1].target[2] > m[0].target[2]]
    assert len(regrips) == turn.max_regrips, "each stalled piece up to the limit lets go and rises"
    assert turn.failed is not None and turn.failed.reason is FailureReason.JOINT_SHORT
    assert turn.failed.subject == "stove_1_button" and "did not turn into its off range (at 1.860)" in str(turn.failed)


def test_a_turn_that_moves_the_knob_keeps_turning_without_regripping():
    state, geometry = stove(1.86, [-0.28, 0.96, 0.0])
    world = libero_world(state, geometry, "turn off the stove")
    turn = Turn("stove_1_button", "off")
    qpos = 1.86
    turn.next_move(world)  # the grip
    for _ in range(6):
        move = turn.next_move(world)
        assert move is not None and move[0].gripper == CLOSED, "a piece that turned the knob is followed by another"
        qpos -= 0.26  # each 15° piece turns the knob 15°
        world.update({**world.state, "stove_1_button_qpos": qpos})
    assert turn.regrips == 0


def can_world(hand: list[float]) -> World:
    """A soup can (6.2 cm across, round) standing on the table, the hand at `hand`."""
    geometry = {"objects": {"can_1": {"size": [0.031, 0.038, 0.031], "center": [0.0, 0.0, 0.0]}}}
    # LIBERO's can meshes stand with their axis along the body's y: rolled 90° about x, upright.
    return libero_world({"hand_pos": hand, "can_1_pos": [0.0, 0.1, 0.95], "can_1_rpy": [90.0, 0.0, 180.0]}, geometry)


def pick_after_approach(rise: float) -> tuple[World, Pick, np.ndarray, list[float]]:
    """A pick of the can whose approach call ended `rise` metres above its grasp point: the world,
    the pick, the grasp point and where the hand is."""
    world = can_world([-0.2, 0.0, 1.17])
    pick = Pick("can_1")
    pick.next_move(world)
    assert pick.grasp is not None
    grasp = pick.grasp.point.copy()
    hand = [float(grasp[0]), float(grasp[1]), float(grasp[2]) + rise]
    world.update({**world.state, "hand_pos": hand})
    return world, pick, grasp, hand


def test_a_pick_whose_hand_stopped_above_the_grasp_point_closes_then_lifts_in_a_call_of_its_own():
    world, pick, grasp, stopped = pick_after_approach(0.015)  # 1.5 cm short: blocked
    close = pick.next_move(world)
    assert close is not None and close[0].gripper == CLOSED and close[0].target[2] == pytest.approx(grasp[2])
    assert len(close) == 1, "a close that may end unreached would stop a chained lift from running"
    lift = pick.next_move(world)
    assert lift is not None and lift[0].gripper == CLOSED and lift[0].target[2] > stopped[2] + 0.05


def test_a_pick_that_got_down_to_the_grasp_point_closes_and_lifts_in_one_call():
    world, pick, _, _ = pick_after_approach(0.002)
    close = pick.next_move(world)
    assert close is not None and close[0].gripper == CLOSED and len(close) == 2
    assert close[1].target[2] > close[0].target[2] + 0.05


def test_a_pick_whose_call_ended_before_the_descent_goes_down_once_more_before_closing():
    world, pick, grasp, hovering = pick_after_approach(0.06)  # still at the hover point
    descent = pick.next_move(world)
    assert descent is not None and descent[0].gripper == OPEN and descent[0].target == pytest.approx(grasp.tolist())
    world.update({**world.state, "hand_pos": hovering})  # blocked there: now it closes
    close = pick.next_move(world)
    assert close is not None and close[0].gripper == CLOSED


def plate_world(graspable: bool = True) -> World:
    plate = {"size": [0.069, 0.069, 0.009], "center": [0.0, 0.0, 0.007], **({} if graspable else {"graspable": False})}
    geometry = {
        "objects": {"plate_1": plate},
        "regions": {"stove_1_cook_region": {"size": [0.075, 0.075, 0.002], "of": "stove_1"}},
    }
    state = {
        "plate_1_pos": [0.0, 0.0, 0.902],
        "plate_1_rpy": [0.0, 0.0, 0.0],
        "stove_1_cook_region_pos": [-0.25, 0.2, 0.905],
    }
    return libero_world(state, geometry, "push the plate onto the stove", [("On", "plate_1", "stove_1_cook_region")])


def test_a_plate_is_lifted_by_its_rim_whatever_the_instruction_says_and_pushed_only_when_not_graspable():
    world = plate_world()
    assert [c.call.tool for c in plan(world)] == ["pick", "place"], "the goal says what to do, not the words"
    assert plan_grasp(world, "plate_1").rim, "13.8 cm across: too wide to hold across, held by the rim"
    assert isinstance(built(world, "pick", object="plate_1"), Pick)
    assert [c.call.tool for c in plan(plate_world(graspable=False))] == ["push"]


def drawer_world(qpos: float) -> World:
    """A cabinet's top drawer (open below -0.14 m along -y, closed above 0) and a bowl to put in it."""
    drawer = {
        "of": "cabinet_1", "type": "slide", "range": [-0.16, 0.01], "open": [None, -0.14], "closed": [0.0, None],
        "axis": [0.0, -1.0, 0.0], "handle_pos": [0.0, -0.13, 1.09], "open_direction": [0.0, 1.0, 0.0],
    }  # fmt: skip
    geometry = {
        "objects": {"bowl_1": {"size": [0.054, 0.054, 0.025], "center": [0.0, 0.0, 0.027]}},
        "joints": {"cabinet_1_top_level": drawer},
        "regions": {"cabinet_1_top_region": {"size": [0.1, 0.08, 0.03], "of": "cabinet_1", "joints": ["cabinet_1_top_level"]}},
    }  # fmt: skip
    state = {
        "bowl_1_pos": [0.0, 0.1, 0.9], "bowl_1_rpy": [0.0, 0.0, 0.0], "cabinet_1_top_level_qpos": qpos,
        "cabinet_1_top_region_pos": [0.0, -0.25, 1.05],
    }  # fmt: skip
    goal = [("Open", "cabinet_1_top_region"), ("In", "bowl_1", "cabinet_1_top_region")]
    return libero_world(state, geometry, "open the top drawer of the cabinet and put the bowl in it", goal)


def test_a_drawer_the_goal_opens_and_then_fills_is_opened_once():
    assert [c.call.tool for c in plan(drawer_world(0.0))] == ["open", "pick", "place"]


def drawer_opening() -> MoveJoint:
    (opening,) = built(drawer_world(0.0), "open", fixture="cabinet_1_top_region").skills
    assert isinstance(opening, MoveJoint)
    return opening


@pytest.mark.parametrize("reading", [-0.15, -0.141])  # LIBERO: open below -0.14; -0.141 is below it, rounded or not
def test_opening_a_drawer_that_is_already_open_does_nothing(reading: float):
    opening = drawer_opening()
    assert opening.next_move(drawer_world(reading)) is None and opening.failed is None


def test_a_drawer_that_reads_its_open_bound_itself_is_pulled():
    opening = drawer_opening()
    assert opening.next_move(drawer_world(-0.14)) is not None and opening.phase is JointPhase.MOVE


def test_a_knob_already_in_its_range_when_the_skill_starts_is_left_alone():
    state, geometry = stove(1.5, [1.0, 0.0, 0.0])  # on already (its on range: 0.5 to 2.1 rad)
    turn = Turn("stove_1_button", "on")
    assert turn.next_move(libero_world(state, geometry, "turn on the stove")) is None
    assert turn.failed is None


def stove_edge_world(pots: int) -> World:
    """Moka pots held by the handle (6 cm from the body's origin) for a cook region whose middle
    lies past the Panda's reach (the sphere 0.815 m around base + (-0.04, 0, 0.08): x ≤ 0.115 here)."""
    return libero_world(
        {
            "hand_pos": [-0.06, 0.2, 1.15], "hand_rpy": [180.0, 0.0, 180.0],
            **{f"pot_{i}_pos": [-0.06, 0.26 - 0.3 * i, 1.08] for i in range(1, pots + 1)},
            **{f"pot_{i}_rpy": [0.0, 0.0, 180.0] for i in range(1, pots + 1)},
            "stove_1_cook_region_pos": [0.19, 0.065, 0.905],
        },
        {
            "objects": {f"pot_{i}": {"size": [0.041, 0.074, 0.076], "center": [0.0, 0.017, 0.01]} for i in range(1, pots + 1)},
            "regions": {"stove_1_cook_region": {"size": [0.075, 0.075, 0.002], "of": "stove_1"}},
        },
        goal=[("On", f"pot_{i}", "stove_1_cook_region") for i in range(1, pots + 1)],
        reach_center=[-0.7, 0.0, 0.992],
        reach_radii=[0.815, 0.815, 0.815],
    )  # fmt: skip


def test_an_object_for_a_region_past_the_reach_is_let_go_where_the_hand_reaches_inside_the_region():
    world = stove_edge_world(1)
    # The pot hangs in the hand from the start, so the place is built as the library builds it for a region.
    place = Place(
        "pot_1",
        lambda w: place_target(w, "on", "stove_1_cook_region", "pot_1"),
        room=lambda w: region_room(w, "stove_1_cook_region"),
    )
    carry = place.next_move(world)
    assert carry is not None and len(carry) > 1
    hand = np.asarray(carry[-1].target)
    assert np.linalg.norm(world.reachable(hand) - hand) < 0.005, f"the hand is sent out of reach, to {hand}"
    assert carry[-1].orientation is not None, "held by its handle, the pot is swung out beyond the hand"
    turn = np.radians(carry[-1].orientation[2] - world.hand_yaw())
    rz = np.array([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0.0, 0.0, 1.0]])
    origin = hand + rz @ place.offset  # the pot's origin below the hand, after the carry's turn
    region, half = np.array([0.19, 0.065]), np.array([0.075, 0.075])
    assert np.all(np.abs(origin[:2] - region) <= half - 0.019), f"the pot's origin ends at {origin[:2]}, off the region"


def test_objects_sharing_a_region_past_the_reach_go_side_by_side_along_its_near_side():
    world = stove_edge_world(2)
    first, second = (place_target(world, "on", "stove_1_cook_region", f"pot_{i}") for i in (1, 2))
    # Across the pots' narrow side (x) they would go one behind the other, the second out of reach.
    assert abs(first[0][1] - second[0][1]) > 0.05 and first[0][0] == pytest.approx(second[0][0])


def cheese_world(milk_xy: list[float]) -> World:
    """A cream cheese box (8.2 × 4.2 cm, long along x) with a milk carton (13 cm tall) at `milk_xy`."""
    geometry = {
        "objects": {
            "cheese_1": {"size": [0.041, 0.021, 0.009], "center": [0.0, 0.0, 0.0]},
            "milk_1": {"size": [0.027, 0.066, 0.026], "center": [0.0, -0.004, 0.0]},
        }
    }
    state = {
        "cheese_1_pos": [0.083, -0.184, 0.92], "cheese_1_rpy": [0.0, 0.0, 180.0],
        "milk_1_pos": [*milk_xy, 0.98], "milk_1_rpy": [90.0, 0.0, 90.0],  # standing: its body y is up
    }  # fmt: skip
    return libero_world(state, geometry)


def test_a_grasp_whose_palm_would_land_on_a_taller_neighbour_slides_along_the_objects_long_side():
    beside = plan_grasp(cheese_world([0.044, -0.086]), "cheese_1")  # the carton overlaps the hand's corner
    assert abs(beside.closing[1]) > 0.99, "held across its narrow side (y)"
    slide = float(beside.point[0]) - 0.083
    assert 0.01 < slide <= 0.041 - 0.012, f"the grasp slides away from the carton along x, by {slide:.3f}"
    apart = plan_grasp(cheese_world([0.044, 0.1]), "cheese_1")  # the carton well clear
    assert apart.point[:2] == pytest.approx([0.083, -0.184])


def test_a_knob_that_reads_at_the_end_of_its_range_is_still_turned():
    # Off is [-0.005, 0]; a reading of 0 (3 decimals) may be a hair past 0, which LIBERO does not count as off.
    state, geometry = stove(0.0, [1.0, 0.0, 0.0])
    grip = Turn("stove_1_button", "off").next_move(libero_world(state, geometry, "turn off the stove"))
    assert grip is not None and grip[-1].gripper == CLOSED


def microwave_world(door: float) -> World:
    """A microwave door (LIBERO's check: closed for any angle above -0.005 rad) standing at `door`."""
    hinge = {
        "of": "microwave_1", "type": "hinge", "unit": "rad", "range": [-2.094, 0.0], "open": [None, -1.3],
        "closed": [-0.005, None], "axis": [0.0, 0.0, 1.0], "anchor": [-0.181, 0.252, 1.016],
        "handle_pos": [-0.237, 0.015, 1.016], "open_direction": [-0.973, 0.23, 0.0],
    }  # fmt: skip
    state = {"microwave_1_microjoint_qpos": -1.579}
    world = libero_world(state, {"joints": {"microwave_1_microjoint": hinge}}, "close the microwave")
    world.update({**world.state, "microwave_1_microjoint_qpos": door})
    return world


def test_a_door_pressed_past_its_limit_counts_as_closed_and_the_hand_lets_go():
    closing = MoveJoint("microwave_1_microjoint", "closed")
    assert closing.next_move(microwave_world(-1.579)) is not None  # the first push
    release = closing.next_move(microwave_world(0.04))  # past its 0 limit: closed in LIBERO's check
    assert (
        release is not None
        and release[0].gripper == OPEN
        and closing.phase is JointPhase.DONE
        and closing.failed is None
    )


def test_a_door_short_of_its_closed_threshold_is_pushed_on():
    closing = MoveJoint("microwave_1_microjoint", "closed")
    closing.next_move(microwave_world(-1.579))
    push = closing.next_move(microwave_world(-0.02))
    assert push is not None and push[0].gripper == CLOSED and closing.phase is JointPhase.MOVE


def test_a_plate_that_cannot_be_pushed_from_behind_is_dragged_by_its_floor_a_few_centimetres_a_call():
    # libero_goal/5: the cabinet stands where the hand would get behind the plate to push it to the stove.
    geometry = {
        "objects": {
            "plate_1": {"size": [0.069, 0.069, 0.009], "center": [0.001, 0.0, 0.007]},
            "cabinet_1": {"size": [0.127, 0.111, 0.109], "center": [0.004, 0.001, 0.114], "pos": [0.04, -0.234, 0.905],
                          "rpy": [0.0, 0.0, 180.0]},
        }
    }  # fmt: skip
    world = libero_world({"plate_1_pos": [0.052, -0.028, 0.902], "plate_1_rpy": [0.0, 0.0, 90.0]}, geometry, "push it")
    goal = np.array([-0.05, 0.21, 0.895])
    move = Push("plate_1", lambda w: goal).next_move(world)
    assert move is not None
    path = [np.asarray(m.target) for m in move[1:]]
    press = path[1]
    drag = path[2:-1]
    assert press[2] == pytest.approx(0.91) and np.allclose(press[:2], [0.053, -0.028], atol=0.003)  # on its floor
    assert all(point[2] == pytest.approx(0.91) for point in drag)
    steps = np.linalg.norm(np.diff(np.array([press, *drag])[:, :2], axis=0), axis=1)
    assert np.all(steps <= DRAG_PACE + 1e-9) and np.allclose(drag[-1][:2], goal[:2], atol=1e-3)
    assert len(move) - 1 < 20  # the step tool takes at most 20 waypoints
    # At the reset yaw the palm's long side (along the closing fingers, here y) would come down on
    # the cabinet 9 cm behind the plate: the hand turns to close along x.
    pressing = move[2].orientation
    assert pressing is not None and abs(float(closing_direction(pressing[2])[0])) == pytest.approx(1.0, abs=1e-3)


def test_a_long_drag_still_fits_in_one_step_call():
    geometry = {
        "objects": {
            "plate_1": {"size": [0.069, 0.069, 0.009], "center": [0.001, 0.0, 0.007]},
            "cabinet_1": {"size": [0.127, 0.111, 0.109], "center": [0.004, 0.001, 0.114], "pos": [0.04, -0.234, 0.905],
                          "rpy": [0.0, 0.0, 180.0]},
        }
    }  # fmt: skip
    world = libero_world({"plate_1_pos": [0.052, -0.028, 0.902], "plate_1_rpy": [0.0, 0.0, 90.0]}, geometry, "push it")
    goal = np.array([-0.35, 0.38, 0.895])  # 0.57 m away: more than 16 pieces at DRAG_PACE
    push = Push("plate_1", lambda w: goal)
    move = push._drag(world, world.box("plate_1").center, goal)
    assert len(move) - 1 <= 20  # the step tool takes at most 20 waypoints
    assert np.allclose(move[-2].target[:2], goal[:2], atol=1e-3)  # and the drag still ends at the goal
