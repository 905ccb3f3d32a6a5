"""The skill library's one entry: a skill call (a tool of the skill tier and its arguments) as the skill
that plays it, for the server's skill tools and the scripted agent alike.

Which skill plays a call follows from stated rules over reset's result, never from a task's name or
its instruction's words:

- the step budget: a try with fewer than `CAREFUL_STEPS` control steps for each placement its goal
  asks for gets the direct skills (few straight segments a call: `handling.Grab`, `carrying.Carry`,
  a direct `Push`); a longer one the careful skills (`pick_place.Pick` and `Place`, clear of
  everything around);
- the target: a region's box or an object's top (`Place`; resting on it, direct), a goal point (the
  origin brought there, let go only where it rests), several objects (on all of them), a neighbour
  (beside it), a hole or a pose (`insertion.Insert`), a post (lowered around it);
- the object: out of the hand's reach (`graspable: false` in the geometry, and outside the
  workspace), it is pushed with a tool the hand can take; a ball is struck so that it rolls to a
  target beyond the reach;
- the fixture: its joints and their ranges (`articulation`), a latch that turns first (`doors`); a part
  a joint holds moved the way the joint lets it (`jointed`): round a horizontal hinge (a lock's latch),
  up an upright slide (a handle low in its housing, once a push did not move it).

A call that cannot be played says why at once (`Failure`: an unknown name, an object not in the
hand, a region inside a closed drawer), with no step run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from faea.contract.goals import PredicateName
from faea.contract.skills import PLACEMENTS, FailureReason
from faea.skills import Chain
from faea.skills.articulation import MoveJoint, Turn, is_knob, joint, joints_of, reached
from faea.skills.carrying import Carry
from faea.skills.clearing import opened_footprint
from faea.skills.constants import CLOSED, HELD_RAISED, OPEN, RELEASE_GAP_BOX_SUPPORT
from faea.skills.doors import OpenDoor, Wipe
from faea.skills.failure import Failure
from faea.skills.grasping import held, palm_clear
from faea.skills.handling import PUSH_CLEAR, Grab, Hold
from faea.skills.insertion import HANDLE_PAD, ToolPush, insertion, insertion_grasp, is_post, ring_fit
from faea.skills.jointed import VERTICAL, Swing, held_up, horizontal_hinge, lifted_along_slide
from faea.skills.lessons import Lessons
from faea.skills.motions import StandUp, Strike
from faea.skills.pick_place import Pick, Place
from faea.skills.pushing import Drive, Pull, Push
from faea.skills.reaching import Reach
from faea.skills.targets import (
    AlignYaw,
    Point,
    aside_face,
    beside,
    clear_spot,
    fills,
    free_at,
    inside,
    is_point,
    place_target,
    region_long_side,
    region_room,
    resting_on,
)
from faea.skills.world import World, reach_along, unit

CAREFUL_STEPS = 160  # control steps a careful pick-and-place takes (LIBERO's median, 135-155, and a margin)
GRASPS_PER_PICK = 3  # grasp candidates one careful pick tries; the next pick of that object starts from the next
TOWARD = {"open": "open", "close": "closed", "turn_on": "on", "turn_off": "off"}  # a fixture skill's range
BALL = 1.15  # an object no longer this many times than its shortest side, every way, is a ball (it rolls)
TOOL = 2.5  # an object this many times longer than wide can push what the hand does not reach
PULLED = 0.7  # a goal this much toward the robot from an object fixed to a joint: it is gripped and pulled


class Skill(Protocol):
    """A skill of the library: the next step call from the world, until None; `failed` once it gives up."""

    failed: Failure | None

    def next_move(self, world: World) -> Chain | None: ...


@dataclass
class Sequence:
    """Skills one after the other; fails with the first that fails."""

    skills: list[Skill]
    failed: Failure | None = None
    index: int = 0

    def next_move(self, world: World) -> Chain | None:
        while self.index < len(self.skills):
            skill = self.skills[self.index]
            move = skill.next_move(world)
            if move is not None:
                return move
            if skill.failed is not None:
                self.failed = skill.failed
                return None
            self.index += 1
        return None

    @property
    def running(self) -> Skill | None:
        """The skill playing now (or the last one, once all have ended)."""
        return self.skills[min(self.index, len(self.skills) - 1)] if self.skills else None


def tight(world: World) -> bool:
    """Whether the try's step budget is tight: fewer than `CAREFUL_STEPS` for each placement the goal asks."""
    placements = sum(1 for p in world.predicates if p.name in (*PLACEMENTS, PredicateName.INSERTED))
    return world.action.max_episode_steps < CAREFUL_STEPS * max(1, placements)


def movable(world: World) -> list[str]:
    """The objects a skill can move: listed in the geometry, with a pose in the state."""
    return [name for name in world.objects() if f"{name}_pos" in world.state]


def fixtures(world: World, toward: str | None = None) -> list[str]:
    """The things a fixture skill can name: regions with joints, and objects that own joints
    (with `toward`, only those with a joint that has that range)."""
    names = {r for r, entry in world.regions().items() if entry.joints}
    names |= {entry.of for entry in world.joints().values() if entry.of}
    if toward is None:
        return sorted(names)
    return sorted(n for n in names if any(getattr(joint(world, j), toward) for j in joints_of(world, n)))


def out_of_reach(world: World, point: np.ndarray, slack: float = 0.02) -> bool:
    """Whether a point lies more than `slack` outside the workspace (the box cut by the reach), its height
    taken into the box (what lies low is reached from above)."""
    point = np.asarray(point, dtype=float).copy()
    point[2] = float(np.clip(point[2], world.low[2], world.high[2]))
    return float(np.linalg.norm(world.reachable(point) - point)) > slack


def unknown(kind: str, name: str, valid: list[str]) -> Failure:
    listed = ", ".join(valid) if valid else "none"
    return Failure(FailureReason.UNKNOWN_NAME, f"no {kind} named {name!r} in this scene; valid: {listed}", name)


def build(world: World, skill: str, arguments: dict[str, str | list[str]], lessons: Lessons) -> Skill | Failure:
    """The library skill for one call, or the `Failure` that says why there is none."""
    builders = {"pick": _pick, "place": _place, "push": _push, "insert": _insert, "upright": _upright,
                "reach": _reach, "wipe": _wipe}  # fmt: skip
    if skill in builders:
        return builders[skill](world, arguments, lessons)
    if skill in (*TOWARD, "press"):
        return _fixture(world, skill, str(arguments["fixture"]), lessons)
    return Failure(FailureReason.UNKNOWN_NAME, f"no skill {skill!r}; the skills: {', '.join(sorted(builders))}")


def _pick(world: World, arguments: dict, lessons: Lessons) -> Skill | Failure:
    name = str(arguments["object"])
    if name not in movable(world):
        return unknown("movable object", name, movable(world))
    inserted = next((p for p in world.predicates if p.name is PredicateName.INSERTED and p.object == name), None)
    if inserted is not None:  # held for what comes next: by its tail for a hole, by its handle onto a post
        return insertion_grasp(world, name, str(inserted.target), lessons, careful=not tight(world))
    if tight(world):
        return Grab(name, lessons=lessons)
    return Pick(name, GRASPS_PER_PICK, attempt=lessons.grasp_start.get(name, 0), offset=lessons.grasp_offset.get(name))


def _target_failure(world: World, name: str, target: str | list[str]) -> Failure | None:
    if name not in movable(world):
        return unknown("movable object", name, movable(world))
    for each in [target] if isinstance(target, str) else target:
        if each == name:
            return Failure(FailureReason.UNKNOWN_NAME, f"{name} cannot go on or in itself: name another target", name)
        if each not in world.regions() and each not in world.objects():
            return unknown("region or object", each, sorted({*world.regions(), *world.objects()} - {name}))
    return None


def _place(world: World, arguments: dict, lessons: Lessons) -> Skill | Failure:
    name, target, relation = str(arguments["object"]), arguments["target"], str(arguments.get("relation", "on"))
    failure = _target_failure(world, name, target)
    if failure is not None:
        return failure
    if relation == "aside" and isinstance(target, str):
        return _aside(world, name, target, lessons)
    if not held(world, name, world.at_reset().box(name).top, HELD_RAISED):
        return Failure(FailureReason.NOT_HELD, f"{name} is not in the hand: pick it first", name)
    if isinstance(target, list):  # on several at once: over their middle, on the highest
        return _at_rest(world, Carry(name, resting_on(name, target), approach=0.03, release=True,
                                     orientation=AlignYaw(name, target[0])), OPEN)  # fmt: skip
    for j in joints_of(world, target) if target in world.regions() else []:  # a region inside a shut drawer or door
        if joint(world, j).closed and reached(world, j, "closed"):
            return Failure(FailureReason.BLOCKED, f"{target} is closed ({j}): open({target!r}) first", j)
    if relation == "beside":
        face = aside_face(world, target)
        carry = Carry(name, beside(name, target, face), approach=0.03, release=True,
                      orientation=AlignYaw(name, target, face))  # fmt: skip
        return _at_rest(world, carry, OPEN)
    if is_point(world, target) or relation in ("at", "above"):
        return _to_point(world, name, target, relation)
    if tight(world):
        where = resting_on(name, target) if relation == "on" else inside(name, target, _threshold(world, "above_m"))
        return _at_rest(world, Carry(name, where, approach=0.03, tolerance=0.003, release=True), OPEN)
    in_region = target in world.regions()
    align = (lambda w: region_long_side(w, target)) if in_region else None
    room = (lambda w: region_room(w, target)) if in_region else None
    snug = relation == "in" and in_region and fills(world, name, target)
    where = lambda w: place_target(w, relation, target, name)  # noqa: E731 - the goal where the carry starts
    return Place(name, where, align, lessons.place_shift.get(name), snug=snug, room=room)


def _aside(world: World, name: str, target: str, lessons: Lessons) -> Skill | Failure:
    """The object out of the way of `target` (a drawer that will open over it), to the nearest free spot
    on the table: set down there when held, else pushed there along the table."""
    opened = opened_footprint(world, target)
    avoid = opened[0] if opened is not None else (world.pos(target)[:2], world.pos(target)[:2])
    here = world.box(name).center

    def start_free(spot: np.ndarray) -> bool:  # a push there starts behind it, where the hand must get down
        direction = unit(np.array([*(spot[:2] - world.pos(name)[:2]), 0.0]))
        start = here - direction * (reach_along(world, name, direction) + PUSH_CLEAR)
        start[2] = world.box(name).bottom
        across = np.cross([0.0, 0.0, 1.0], direction)  # the fingers close across the push
        return free_at(world, name, start) and palm_clear(world, name, start, across)

    held_now = held(world, name, world.at_reset().box(name).top, HELD_RAISED)
    spot = clear_spot(world, name, avoid, None if held_now else start_free)
    if spot is None:
        return Failure(FailureReason.BLOCKED, f"no free spot on the table to set {name} down clear of {target}", name)
    if held_now:
        floor = world.at_reset().box(name).bottom
        return Place(name, lambda w: (spot, floor))
    center = spot + (world.box(name).center - world.pos(name))  # the push moves the box centre there
    return Push(name, lambda w: center, tolerance=0.01, direct=tight(world), lessons=lessons)


def _to_point(world: World, name: str, target: str, relation: str) -> Skill:
    """The object's origin to a goal point: set down where it rests there (let go), else held there."""
    below = float(world.pos(name)[2]) - world.box(name).bottom  # the origin above the object's bottom
    floor = world.at_reset().box(name).bottom

    def where(w: World) -> np.ndarray:
        point = w.pos(target).copy()
        point[2] = max(float(point[2]) + (0.02 if relation == "above" else 0.0), floor + below)
        return point

    resting = float(where(world)[2]) <= floor + below + RELEASE_GAP_BOX_SUPPORT and relation != "above"
    if resting:
        carry = Carry(name, where, approach=0.03, tolerance=0.005, release=True)
        return _at_rest(world, carry, OPEN)
    # Held there: with the time for it, over the point first, clear of what is around (a wall on the way),
    # and down onto it by the object's own height (through a hoop's ring, not into its side).
    height = world.box(name).top - world.box(name).bottom
    return Carry(name, where, approach=0.0 if tight(world) else max(0.03, height), tolerance=0.005, hold=3)


def _threshold(world: World, name: str) -> float | None:
    thresholds = world.goal.thresholds
    return getattr(thresholds, name) if thresholds is not None else None


def _at_rest(world: World, skill: Skill, gripper: float) -> Skill:
    """Followed by the hand held still, where the benchmark wants the robot at rest."""
    thresholds = world.goal.thresholds
    return Sequence([skill, Hold(gripper)]) if thresholds is not None and thresholds.at_rest else skill


def _push(world: World, arguments: dict, lessons: Lessons) -> Skill | Failure:
    name, target = str(arguments["object"]), arguments["target"]
    if isinstance(target, list):
        return Failure(FailureReason.UNKNOWN_NAME, "push takes one target, not a list", name)
    failure = _target_failure(world, name, target)
    if failure is not None:
        return failure
    goal = lambda w: place_target(w, "on", target, name)[0]  # noqa: E731 - a region's centre, an object's origin
    # A goal point is for the object's position (as in `_to_point`); a push measures the box, so aims it there.
    pushed = _box_at(name, goal) if is_point(world, target) else goal
    rested = world.at_reset()
    holding = [o for o in movable(world) if o != name and held(world, o, rested.box(o).top, HELD_RAISED)]
    if holding:  # the fingers are taken: push with what they hold
        return _at_rest(world, ToolPush(holding[0], name, goal, lessons=lessons), CLOSED)
    if out_of_reach(world, world.pos(name)):  # the hand cannot get behind it: push with a tool it can take
        return _tool_push(world, name, goal, lessons)
    size = np.asarray(world.objects()[name].size, dtype=float)
    if float(size.max()) <= BALL * float(size.min()) and out_of_reach(world, goal(world)):
        return _at_rest(world, Strike(name, goal, lessons=lessons), CLOSED)  # a ball rolls on to it
    radius = world.regions()[target].radius if target in world.regions() else None
    within = min(radius or 0.02, 0.02) / 2  # a point a joint holds: half the goal's radius, at most 1 cm
    hinge = None if world.graspable(name) else horizontal_hinge(world, name)
    if hinge is not None:  # a lever, a lock's latch: round its axis, not along the chord
        return Swing(name, goal, joint=hinge, tolerance=within)
    if held_up(world, name) and abs(float(unit(goal(world) - world.pos(name))[2])) > VERTICAL:
        return Drive(name, goal, tolerance=within)  # a button, a handle: up or down
    lift = lifted_along_slide(world, name, goal) if name in lessons.grip_instead else None
    if lift is not None:  # pushed, a handle low in its housing did not rise: gripped by its point and lifted
        return Pull(name, lift, tolerance=within, grip_at_point=True)
    radius = _threshold(world, "horizontal_m") or _threshold(world, "distance_m")
    if not world.graspable(name) and target in world.regions():
        radius = world.regions()[target].radius or radius  # fixed to a joint: as close as the goal's radius asks
        toward = unit(np.array([*(world.base[:2] - world.pos(name)[:2]), 0.0]))
        pulled = float(np.dot(unit(goal(world) - world.pos(name)), toward)) > PULLED  # toward the robot: gripped
        if pulled != (name in lessons.grip_instead):  # ... or the other way, where that failed before
            return Pull(name, goal, tolerance=min(radius or 0.02, 0.04) / 2)
        if not tight(world):
            return Push(name, pushed, tolerance=min(radius or 0.03, 0.04) / 2, lessons=lessons)
    if tight(world):
        push = Push(name, pushed, tolerance=(radius or 0.04) / 2, pushes=3, direct=True, lessons=lessons)
        return _at_rest(world, push, CLOSED)
    return Push(name, pushed, lessons=lessons)


def _box_at(name: str, origin_goal: Point) -> Point:
    """Where the object's box centre is once its position (the state's, what a goal point tests) is at
    `origin_goal`: a push measures the box, and a point on a fixture (a button's face) is off its centre."""
    return lambda w: origin_goal(w) + (w.box(name).center - w.pos(name))


def _tool_push(world: World, name: str, goal: Point, lessons: Lessons) -> Skill | Failure:
    tools = [
        other
        for other in movable(world)
        if other != name and world.graspable(other) and not out_of_reach(world, world.pos(other))
        and (lambda e: e[1] >= TOOL * e[3])(world.box(other).horizontal_extents())
    ]  # fmt: skip
    if not tools:
        detail = f"{name} lies beyond the hand's reach and there is no tool to push it with"
        return Failure(FailureReason.UNREACHABLE, detail, name)
    tool = tools[0]
    half = world.box(tool).horizontal_extents()[1]
    grab = Grab(tool, along=-half / 2, toward=lambda w: w.pos(name), lessons=lessons)  # its far end points at it
    return _at_rest(world, Sequence([grab, ToolPush(tool, name, goal, lessons=lessons)]), CLOSED)


def _insert(world: World, arguments: dict, lessons: Lessons) -> Skill | Failure:
    name, target = str(arguments["object"]), str(arguments["target"])
    failure = _target_failure(world, name, target)
    if failure is not None:
        return failure
    if not held(world, name, world.at_reset().box(name).top, HELD_RAISED):
        return Failure(FailureReason.NOT_HELD, f"{name} is not in the hand: pick it first", name)
    into = insertion(world, name, target, lessons)
    if into is not None:
        return into
    if is_post(world, target):
        return ring_fit(world, name, target)
    return _to_point(world, name, target, "at")


def _upright(world: World, arguments: dict, lessons: Lessons) -> Skill | Failure:
    name = str(arguments["object"])
    if name not in movable(world):
        return unknown("movable object", name, movable(world))
    return StandUp(name, lessons=lessons)


def _reach(world: World, arguments: dict, lessons: Lessons) -> Skill | Failure:
    target = str(arguments["target"])
    if target not in world.regions() and target not in world.objects():
        return unknown("region or point", target, sorted(world.regions()))
    radius = world.regions()[target].radius if target in world.regions() else None
    return Reach(target, tolerance=min(radius or 0.01, 0.01))


def _wipe(world: World, arguments: dict, lessons: Lessons) -> Skill | Failure:
    if world.geometry.markers is None:
        return Failure(FailureReason.UNKNOWN_NAME, "this scene has no markings to wipe (geometry.markers)")
    return Wipe(lessons=lessons)


def _fixture(world: World, skill: str, fixture: str, lessons: Lessons) -> Skill | Failure:
    toward = TOWARD.get(skill, "closed")
    if not fixtures(world):
        return Failure(FailureReason.NO_SUCH_FIXTURE, "this scene has no articulated fixture (reset lists no joints)")
    names = [j for j in joints_of(world, fixture) if getattr(joint(world, j), toward)]
    if not names:
        valid = ", ".join(fixtures(world, toward)) or "none"
        why = (
            f"{fixture!r} has no joint with an {toward!r} range"
            if joints_of(world, fixture)
            else f"no fixture {fixture!r}"
        )
        return Failure(FailureReason.NO_SUCH_FIXTURE, f"{why}; fixtures that can be {toward}: {valid}", fixture)
    chosen = names if skill in ("close", "turn_off") else names[:1]  # every joint must get there; one suffices
    return Sequence([_joint_skill(world, j, toward, lessons) for j in chosen])


def _joint_skill(world: World, name: str, toward: str, lessons: Lessons) -> Skill:
    entry = joint(world, name)
    if entry.latch is not None and toward == "open":
        return OpenDoor(name, entry.latch, lessons=lessons)
    if is_knob(world, name):
        return Turn(name, toward)
    return MoveJoint(name, toward, approaches=lessons.joint_approach.get(name, 0))


__all__ = ["CAREFUL_STEPS", "GRASPS_PER_PICK", "HANDLE_PAD", "Sequence", "Skill", "build", "fixtures", "movable"]
