"""From a structured goal to skills: LIBERO's BDDL predicates, as `reset` returns them.

The plan reads only the tool results: the predicates (``["On", "akita_black_bowl_1", "plate_1"]``),
the geometry (sizes, regions and the joints they test) and the state. Predicates are ordered so
that a container is opened before something goes in and closed after, and switches come first.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.skills import Move, NoSkillError, TryReport
from faea.skills.articulation import MoveJoint, Turn, is_knob, joint, joints_of, reached
from faea.skills.failure import Failure
from faea.skills.lessons import Lessons
from faea.skills.pick_place import (
    ELONGATED,
    REACH_SLACK,
    Pick,
    Place,
    Sequence,
    Where,
    reach_miss,
)
from faea.skills.pushing import Push
from faea.skills.world import World

ORDER = {"Open": 0, "TurnOn": 1, "TurnOff": 1, "On": 2, "In": 2, "Close": 3}
SNUG = 0.8  # an object whose long side takes this share of a region's longer side barely fits in it
SPREAD = 0.65  # objects sharing a region go this fraction of its half-extent either side of its centre
SWITCHES = {"Open": "open", "Close": "closed", "TurnOn": "on", "TurnOff": "off"}
ROOM_MARGIN = 0.02  # an origin pulled toward the robot stays this far inside its region's sides


def regions(world: World) -> dict[str, Any]:
    return world.geometry.get("regions", {})


def region_box(world: World, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A region's centre (from the state, where it moves with its object) and world half-extents."""
    center = np.asarray(world.state[f"{name}_pos"], dtype=float)
    return center, np.asarray(regions(world)[name].get("size", [0.02, 0.02, 0.02]), dtype=float)


def place_target(
    world: World, relation: str, target: str, obj: str = "", spot: tuple[int, int] = (0, 1)
) -> tuple[np.ndarray, float]:
    """Where the held object's origin goes (xy) and the height its bottom rests on.

    `spot` is (index, count) when `count` objects share one region: they are spread evenly over
    the middle `SPREAD` of the region, along the world axis across which the object is narrower.
    """
    if target in regions(world):
        center, half = region_box(world, target)
        index, count = spot
        if count > 1:
            box = world.box(obj)
            _, _, short_dir, _ = box.horizontal_extents()
            axis = 0 if abs(short_dir[0]) >= abs(short_dir[1]) else 1
            # A region whose middle is out of reach is filled along its near side (`Place.room`):
            # the objects then go side by side along that side, across the reach's pull.
            pull = reach_miss(world, center[:2], float(center[2] + half[2]) + box.top - box.bottom)
            if float(np.linalg.norm(pull)) >= REACH_SLACK:
                axis = 1 if abs(pull[0]) >= abs(pull[1]) else 0
            center = center.copy()
            center[axis] += (index / (count - 1) - 0.5) * 2 * SPREAD * half[axis]
        if relation == "In":  # LIBERO: the origin inside the region's box (its bottom lowered 1 cm)
            return center, max(float(center[2] - half[2]), world.support_height())
        return center, float(center[2] + half[2])  # On a region: just above its top face
    box = world.box(target)
    return world.pos(target), box.top  # On an object: LIBERO wants the origins within 3 cm


def region_room(world: World, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The xy box inside a region where an object's origin may end, `ROOM_MARGIN` in from its sides."""
    center, half = region_box(world, name)
    inset = np.maximum(half[:2] - ROOM_MARGIN, 0.0)
    return center[:2] - inset, center[:2] + inset


def region_long_side(world: World, name: str) -> np.ndarray | None:
    """The world axis a region is long along, where it is (a slot of a caddy), else None."""
    _, half = region_box(world, name)
    if max(half[0], half[1]) < ELONGATED * min(half[0], half[1]):
        return None
    return np.array([1.0, 0.0, 0.0]) if half[0] > half[1] else np.array([0.0, 1.0, 0.0])


def fills(world: World, name: str, region: str) -> bool:
    """Whether the object's long side takes `SNUG` or more of the region's longer side (a book in a
    caddy's compartment): then a few centimetres off put it on the region's rim."""
    _, half = region_box(world, region)
    _, long_half, _, _ = world.box(name).horizontal_extents()
    return long_half >= SNUG * max(float(half[0]), float(half[1]))


def pushed(world: World) -> bool:
    """Slide it rather than lift it: only where the instruction says push. Anything else is lifted,
    a plate too wide to hold across by its rim (pushed, a plate stops at a stove's edge or a
    cabinet's side, and never gets onto a raised goal)."""
    return "push" in world.instruction.lower().split()


def ordered(predicates: list[list[str]]) -> list[list[str]]:
    """Switches and opening first, closing last (`ORDER`); and an object goes onto another only
    after that other has been put where it goes (stack a bowl on a bowl once that one is in the
    tray: carrying the lower one would spill the upper)."""
    moved = {p[1]: p for p in predicates if p[0] in ("On", "In") and len(p) == 3}

    def depth(predicate: list[str], seen: tuple[str, ...] = ()) -> int:
        target = predicate[2] if predicate[0] in ("On", "In") and len(predicate) == 3 else None
        if target in moved and target not in seen:
            return 1 + depth(moved[target], (*seen, target))
        return 0

    return sorted(predicates, key=lambda p: (ORDER.get(p[0], 9), depth(p)))


def plan(world: World, lessons: Lessons | None = None, grasp_attempts: int = 3) -> Sequence:
    """The skills that bring the goal's predicates about, in order, with the lessons of earlier tries
    (`grasp_attempts`: grasps a Pick tries within one try before the try gives up)."""
    lessons = lessons or Lessons()
    predicates = ordered(world.goal.get("predicates", []))
    skills: list[Any] = []
    opened: set[str] = set()
    sharing: dict[str, list[str]] = {}  # a target region -> the objects that go on or in it, in order
    placements: list[tuple[str, Where]] = []  # each object placed, and where it goes
    for head, *args in predicates:
        if head in ("On", "In") and len(args) == 2:
            sharing.setdefault(args[1], []).append(args[0])
    for predicate in predicates:
        head, *args = predicate
        if head in ("On", "In") and len(args) == 2:
            obj, target = args
            for name in joints_of(world, target) if target in regions(world) else []:
                if "open" in joint(world, name) and not reached(world, name, "open") and name not in opened:
                    skills.append(_move_joint(name, "open", lessons))  # a closed drawer or door: open it first
                    opened.add(name)
            spot = sharing[target].index(obj), len(sharing[target])
            where = lambda w, r=head, t=target, o=obj, k=spot: place_target(w, r, t, o, k)  # noqa: E731 - bound per predicate
            in_region = target in regions(world)
            align = (lambda w, t=target: region_long_side(w, t)) if in_region else None
            room = (lambda w, t=target: region_room(w, t)) if in_region else None
            shift = lessons.place_shift.get(obj)
            if pushed(world):
                skills.append(Push(obj, _shifted(where, shift)))
            else:
                start = lessons.grasp_start.get(obj, 0)
                grasp = Pick(obj, grasp_attempts, attempt=start, offset=lessons.grasp_offset.get(obj))
                # Into a container the body must clear its walls; on a surface (a stove) only the origin counts.
                snug = head == "In" and in_region and fills(world, obj, target)
                skills += [grasp, Place(obj, where, align, shift, snug=snug, room=room)]
            placements.append((obj, where))
        elif head in SWITCHES and len(args) == 1:
            toward = SWITCHES[head]
            names = [n for n in joints_of(world, args[0]) if toward in joint(world, n)]
            if not names:
                raise NoSkillError(f"no joint of {args[0]} has a {toward!r} range for the goal {predicate}")
            # Open/TurnOn: one joint suffices; Close/TurnOff: every joint must get there.
            chosen = names if head in ("Close", "TurnOff") else names[:1]
            skills += [
                Turn(name, toward) if is_knob(world, name) else _move_joint(name, toward, lessons)
                for name in chosen
                if name not in opened or toward != "open"
            ]
            if toward == "open":
                opened.update(chosen)  # an object then put in it finds it open: no second opening
        else:
            raise NoSkillError(f"no scripted skill for the goal {predicate}; set ANTHROPIC_API_KEY to run Claude on it")
    sequence = Sequence(skills)
    sequence.placements = placements
    return sequence


def _move_joint(name: str, toward: str, lessons: Lessons) -> MoveJoint:
    return MoveJoint(name, toward, approaches=lessons.joint_approach.get(name, 0))


def _shifted(where: Where, shift: np.ndarray | None) -> Where:
    if shift is None:
        return where

    def moved(world: World) -> tuple[np.ndarray, float]:
        goal, floor = where(world)
        goal = goal.copy()
        goal[:2] += shift[:2]
        return goal, floor

    return moved


class GoalStrategy:
    """Plays the plan for a benchmark's structured goal, re-planned at every try."""

    def __init__(self, task: str, lessons: Lessons | None = None, grasp_attempts: int = 3) -> None:
        self.task = task
        self.lessons = lessons or Lessons()
        self.grasp_attempts = grasp_attempts
        self.world: World | None = None
        self.sequence: Sequence | None = None
        self.settle = 0

    def start(self, opening: dict[str, Any], attempt: int, previous: TryReport | None) -> None:
        if previous is not None and not previous.success and self.world is not None and self.sequence is not None:
            last, placed = self.world, self.sequence.placements

            def placements(state: dict[str, Any]) -> list[tuple[str, np.ndarray, np.ndarray]]:
                last.update(state)
                return [(name, last.pos(name), where(last)[0]) for name, where in placed if last.has(name)]

            self.lessons.learn(previous, self.grasp_attempts, placements)
        self.world = World(opening)
        self.sequence = plan(self.world, self.lessons, self.grasp_attempts)
        self.settle = 0

    @property
    def failure(self) -> Failure | None:
        return self.sequence.failed if self.sequence is not None else None

    @property
    def notes(self) -> list[str]:
        return self.lessons.notes

    def next_move(self, state: dict[str, Any]) -> Move | None:
        assert self.world is not None and self.sequence is not None
        self.world.update(state)
        move = self.sequence.next_move(self.world)
        if move is not None:
            return move
        if self.sequence.failed is None and self.settle < 2:  # let the scene come to rest for the check
            self.settle += 1
            return Move(self.world.clip(self.world.hand), -1.0, 10)
        return None


def covers(task: str, instruction: str) -> bool:
    return True  # whether every predicate has a skill is known at reset, from the goal
