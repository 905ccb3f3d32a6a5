"""The library's dispatch (`faea.skills.library.build`): which skill plays a call, from stated rules over the
world (the step budget, the target, the object, the hand), each on a world built by hand."""

from __future__ import annotations

from typing import Any

from faea.contract.skills import FailureReason
from faea.skills.carrying import Carry
from faea.skills.handling import Grab
from faea.skills.insertion import ToolPush
from faea.skills.lessons import Lessons
from faea.skills.library import CAREFUL_STEPS, build, tight
from faea.skills.pick_place import Pick
from faea.skills.pushing import Drive, Pull, Push
from faea.skills.world import World
from tests.skills.worlds import world

# MetaWorld-like: a position-only hand over a table at z 0, the robot base at the origin, facing +y.
TABLE = {"position_low": [-0.5, 0.35, 0.05], "position_high": [0.5, 0.9, 0.3], "base_position": [0.0, 0.0, 0.0]}
HAND = {"hand_pos": [0.0, 0.6, 0.2], "gripper_opening": 1.0}


def scene(objects: dict[str, Any], state: dict[str, Any], goal: list[tuple[Any, ...]], steps: int = 500) -> World:
    regions = {"goal": {"radius": 0.03}}
    return world(
        {**TABLE, "max_episode_steps": steps}, {"objects": objects, "regions": regions}, {**HAND, **state}, goal=goal
    )


def built(w: World, tool: str, **arguments: Any) -> Any:
    return build(w, tool, arguments, Lessons())


FIXED = {"size": [0.02, 0.01, 0.02], "graspable": False}


def test_what_a_joint_holds_up_is_pressed_down_or_lifted_to_its_goal():
    button = scene(
        {"button": FIXED}, {"button_pos": [0.0, 0.8, 0.2], "goal_pos": [0.0, 0.8, 0.11]}, [("At", "button", "goal")]
    )
    drive = built(button, "push", object="button", target="goal")
    assert isinstance(drive, Drive)
    segments = drive.next_move(button)
    assert segments is not None and segments[-2].target[2] > 0.22 > segments[-1].target[2], "pressed down from above"
    lever = scene(
        {"lever": FIXED}, {"lever_pos": [0.0, 0.8, 0.1], "goal_pos": [0.0, 0.8, 0.2]}, [("At", "lever", "goal")]
    )
    lift = built(lever, "push", object="lever", target="goal")
    assert isinstance(lift, Drive) and lift.next_move(lever)[-2].target[2] < 0.1, "it comes in below it to lift it"  # type: ignore[index]


def test_what_a_joint_holds_comes_toward_the_robot_gripped_and_away_pushed():
    handle = {"drawer_handle_pos": [0.0, 0.75, 0.09], "goal_pos": [0.0, 0.55, 0.09]}
    pulled = scene({"drawer_handle": FIXED}, handle, [("At", "drawer_handle", "goal")])
    pull = built(pulled, "push", object="drawer_handle", target="goal")
    assert isinstance(pull, Pull)
    grip = pull.next_move(pulled)
    assert grip is not None and [s.gripper for s in grip][-2:] == [1.0, 1.0], "closed on it, then dragged"
    pushed = scene(
        {"drawer_handle": FIXED}, {**handle, "goal_pos": [0.0, 0.85, 0.09]}, [("At", "drawer_handle", "goal")]
    )
    assert isinstance(built(pushed, "push", object="drawer_handle", target="goal"), Push)


def test_a_push_made_with_something_in_the_hand_pushes_with_it():
    stick = {"size": [0.1, 0.01, 0.01]}
    state = {"stick_pos": [0.0, 0.6, 0.15], "box_pos": [0.2, 0.7, 0.02], "goal_pos": [0.35, 0.7, 0.02]}
    w = scene({"stick": stick, "box": {"size": [0.03, 0.03, 0.02], "graspable": False}}, state, [("At", "box", "goal")])
    w.update({**w.state, "stick_pos": [0.0, 0.6, 0.18], "gripper_opening": 0.5})  # lifted with the hand
    assert isinstance(built(w, "push", object="box", target="goal"), ToolPush)


def test_a_goal_point_in_the_air_holds_the_object_there_and_one_on_the_table_lets_it_go():
    state = {"puck_pos": [0.0, 0.6, 0.02], "goal_pos": [0.1, 0.8, 0.25]}
    air = scene({"puck": {"size": [0.02, 0.02, 0.02]}}, state, [("At", "puck", "goal")])
    air.update({**air.state, "puck_pos": [0.0, 0.6, 0.15], "hand_pos": [0.0, 0.6, 0.17], "gripper_opening": 0.5})
    held = built(air, "place", object="puck", target="goal", relation="at")
    assert isinstance(held, Carry) and not held.release and held.hold > 0
    table = scene(
        {"puck": {"size": [0.02, 0.02, 0.02]}}, {**state, "goal_pos": [0.1, 0.8, 0.0]}, [("At", "puck", "goal")]
    )
    table.update({**table.state, "puck_pos": [0.0, 0.6, 0.15], "hand_pos": [0.0, 0.6, 0.17], "gripper_opening": 0.5})
    set_down = built(table, "place", object="puck", target="goal", relation="at")
    assert isinstance(set_down, Carry) and set_down.release


def test_the_step_budget_chooses_the_direct_skills_or_the_careful_ones():
    cube = {"cube": {"size": [0.02, 0.02, 0.02]}}
    state = {"cube_pos": [0.0, 0.6, 0.02], "goal_pos": [0.1, 0.7, 0.1]}
    short = scene(cube, state, [("At", "cube", "goal")], steps=50)
    long = scene(cube, state, [("At", "cube", "goal")], steps=CAREFUL_STEPS)
    assert tight(short) and not tight(long)
    assert isinstance(built(short, "pick", object="cube"), Grab) and isinstance(
        built(long, "pick", object="cube"), Pick
    )
    two = scene(cube, state, [("At", "cube", "goal"), ("Lift", "cube")], steps=CAREFUL_STEPS)
    assert not tight(two), "a lift is no placement"
    peg = scene({"peg": {"size": [0.1, 0.02, 0.02]}}, {"peg_pos": [0.0, 0.6, 0.02]}, [("Inserted", "peg", "goal")])
    assert isinstance(built(peg, "pick", object="peg"), Pick), "held for the insertion, by the careful pick"


def test_a_call_that_cannot_be_played_says_why_and_what_is_valid():
    w = scene({"cube": {"size": [0.02, 0.02, 0.02]}}, {"cube_pos": [0.0, 0.6, 0.02]}, [("Lift", "cube")])
    unknown = built(w, "pick", object="mug")
    assert unknown.reason is FailureReason.UNKNOWN_NAME and "valid: cube" in unknown.detail
    assert built(w, "place", object="cube", target="goal").reason is FailureReason.NOT_HELD
    assert built(w, "open", fixture="drawer").reason is FailureReason.NO_SUCH_FIXTURE
    assert built(w, "fly", object="cube").reason is FailureReason.UNKNOWN_NAME
