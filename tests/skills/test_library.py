"""The library's dispatch (`faea.skills.library.build`): which skill plays a call, from stated rules over the
world (the step budget, the target, the object, the hand), each on a world built by hand."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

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


def test_a_handle_low_on_an_upright_slide_is_gripped_by_its_point_and_lifted_along_the_slide():
    # A handle sticking out of its housing near the table (nothing under it to lift it by) on a vertical
    # slide, its goal up and 5 cm to the side of the slide's line. Once a push has failed to move it there,
    # it is gripped at the point the state reports (its end, not its box's middle by the housing), then
    # lifted on from there, up the line only.
    handle = {"size": [0.04, 0.01, 0.01], "center": [-0.035, 0.0, 0.0], "graspable": False}
    joint = {"of": "handle", "type": "slide", "unit": "m", "range": [-0.1, 0.0], "axis": [0.0, 0.0, 1.0],
             "handle_pos": [-0.18, 0.73, 0.05]}  # fmt: skip
    state = {"handle_pos": [-0.18, 0.73, 0.05], "goal_pos": [-0.13, 0.73, 0.17], "handle_joint_qpos": -0.1}
    w = world(
        {**TABLE, "max_episode_steps": 500},
        {"objects": {"handle": handle}, "regions": {"goal": {"radius": 0.08}}, "joints": {"handle_joint": joint}},
        {**HAND, **state},
        goal=[("At", "handle", "goal")],
    )
    assert isinstance(built(w, "push", object="handle", target="goal"), Push), "pushed first, as any fixed part"
    pushed = Lessons()
    pushed.grip_instead.add("handle")  # ... and that push did not bring it there
    pull = build(w, "push", {"object": "handle", "target": "goal"}, pushed)
    assert isinstance(pull, Pull)
    chain = pull.next_move(w)
    assert chain is not None
    closed_at, first_drag = np.array(chain[-2].target), np.array(chain[-1].target)
    assert closed_at == pytest.approx([-0.18, 0.73, 0.05]), "closed on the handle's end"
    assert first_drag[:2] == pytest.approx(closed_at[:2]) and first_drag[2] > closed_at[2], "up from there"
    assert pull.where(w) == pytest.approx([-0.18, 0.73, 0.17]), "to the slide's point nearest the goal"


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


def test_a_push_to_a_goal_point_brings_the_objects_position_there_not_its_box_centre():
    # A button whose reported point is its front face, its box reaching 3 cm behind it: the goal point
    # 3 cm in is met once the face gets there, so the push drives the box's centre 3 cm past it.
    button = {"size": [0.03, 0.03, 0.03], "center": [0.0, 0.03, 0.0], "graspable": False}
    state = {"button_pos": [0.0, 0.66, 0.2], "goal_pos": [0.0, 0.69, 0.2]}
    w = scene({"button": button}, state, [("At", "button", "goal")])
    push = built(w, "push", object="button", target="goal")
    assert isinstance(push, Push)
    assert list(push.where(w)) == [0.0, 0.72, 0.2], "the box centre where the face meets the goal"
    assert push.next_move(w) is not None, "the box centre already at the goal point is not the goal"


def test_an_object_held_at_a_goal_point_in_the_air_comes_down_onto_it_from_above_when_there_is_time():
    # A ball carried straight at a point inside a hoop's ring met the ring's side and stopped short.
    ball = {"ball": {"size": [0.03, 0.03, 0.03]}}
    state = {"ball_pos": [0.0, 0.6, 0.03], "goal_pos": [-0.1, 0.8, 0.18]}
    lifted = {"ball_pos": [0.0, 0.6, 0.15], "hand_pos": [0.0, 0.6, 0.17], "gripper_opening": 0.5}
    for steps, approach in ((500, 0.06), (50, 0.0)):  # by its own height; under a tight budget, straight there
        w = scene(ball, state, [("At", "ball", "goal")], steps=steps)
        w.update({**w.state, **lifted})
        carry = built(w, "place", object="ball", target="goal", relation="at")
        assert isinstance(carry, Carry) and carry.approach == approach and not carry.release
        first = carry.next_move(w)
        assert first is not None
        assert (first[-1].target[2] > 0.2 + 0.05) == (approach > 0), "over the point first, with the time for it"


def test_a_push_that_left_what_a_joint_holds_where_it_was_pushes_it_across_the_line_next():
    # A dial's rim point pushed straight at its goal (behind the dial's axis) did not turn the dial.
    dial = {"size": [0.05, 0.05, 0.018], "center": [0.0, 0.05, 0.018], "graspable": False}
    w = scene({"dial": dial}, {"dial_pos": [-0.1, 0.73, 0.0], "goal_pos": [-0.1, 0.81, 0.03]}, [("At", "dial", "goal")])
    push = built(w, "push", object="dial", target="goal")
    assert isinstance(push, Push)

    def stroke(moves: Any) -> np.ndarray:  # the push's line: from behind the object through it
        return np.asarray(moves[3].target) - np.asarray(moves[2].target)

    first = stroke(push.next_move(w))
    assert abs(first[0]) < 1e-6 < first[1], "straight at the goal first"
    across = stroke(push.next_move(w))  # the state shows the dial where it was
    assert abs(across[1]) < 1e-6 < abs(across[0]), "then across the line to the goal"
    back = stroke(push.next_move(w))
    assert np.sign(back[0]) == -np.sign(across[0]), "the other way, where that stuck too"
    w.update({**w.state, "dial_pos": [-0.08, 0.75, 0.0]})  # it turned
    again = stroke(push.next_move(w))
    assert float(np.dot(again[:2], [0.0, 1.0])) > 0, "moved: re-aimed at the goal"


def _ring_over(post: dict[str, Any], ring_yaw: float) -> tuple[World, list[float]]:
    """A ring held by its handle, 30° off, carried onto `post`: the yaw its carry's first moves hold."""
    from faea.skills.insertion import ring_fit

    geometry = {"objects": {"ring": {"size": [0.08, 0.04, 0.01]}, "post": {**post, "pos": [0.1, 0.7, 0.1]}}}
    state = {"hand_pos": [-0.1, 0.55, 0.2], "hand_rpy": [180.0, 0.0, 30.0], "gripper_opening": 0.3}
    state |= {"ring_pos": [-0.08, 0.57, 0.17], "ring_rpy": [0.0, 0.0, ring_yaw], "post_pos": [0.1, 0.7, 0.1]}
    spec = {**TABLE, "orientation_control": True, "yaw_range_deg": [-150.0, 150.0], "max_episode_steps": 500}
    w = world(spec, geometry, {**HAND, **state}, goal=[("Inserted", "ring", "post")])
    moves = ring_fit(w, "ring", "post").next_move(w)
    assert moves, "the carry moves"
    return w, [m.orientation[2] for m in moves if m.orientation is not None]


def test_a_ring_carried_onto_a_square_post_is_turned_square_with_it_and_onto_a_long_one_is_not():
    square = {"size": [0.016, 0.016, 0.1], "rpy": [0.0, 0.0, 0.0]}
    _, yaws = _ring_over(square, ring_yaw=29.8)
    assert yaws and all(abs((29.8 + (yaw - 30.0) + 45.0) % 90.0 - 45.0) < 1.0 for yaw in yaws), yaws
    turned = {**square, "rpy": [0.0, 0.0, 20.0]}  # the post's own yaw counts
    _, yaws = _ring_over(turned, ring_yaw=29.8)
    assert yaws and all(abs((29.8 + (yaw - 30.0) - 20.0 + 45.0) % 90.0 - 45.0) < 1.0 for yaw in yaws), yaws
    long = {"size": [0.05, 0.016, 0.1], "rpy": [0.0, 0.0, 0.0]}  # not square: the smallest reachable turn
    _, yaws = _ring_over(long, ring_yaw=29.8)
    assert all(abs((yaw - 30.0) % 10.0) < 1e-6 or abs((yaw - 30.0) % 10.0 - 10.0) < 1e-6 for yaw in yaws), yaws
