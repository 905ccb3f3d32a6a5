"""Where a skill grasps an object: across its narrow side, on a chord, its handle, or its rim (the one
grasp planner every skill that takes hold of something uses).

The rules, from the scene geometry reset returns: an object that fits between the open fingers
is held across its narrow side; a tall round one a little too wide on a chord off its centre; a
wider one by its handle where its collision box reaches well past its origin, else on its rim,
from the side facing the robot first; a candidate whose open fingers would come down on a
neighbour is passed over while a clear one remains; a grasp across the narrow side whose palm
would come down on a taller neighbour slides along the object's long side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from faea.skills.constants import (
    EMPTY_MARGIN,
    FINGER_DEPTH,
    FINGER_REACH,
    GRIP_WIDTH,
    HELD_REACH,
    HELD_RISE_FINGERS_CLOSED,
)
from faea.skills.world import World, unit, wrap, yaw_of

RIM_INSET = 0.012  # a rim grasp closes this far inside the outer edge (a bowl's wall is ~5 mm thick)
HANDLE_OFFSET = 0.2  # a box reaching this fraction of its half-length past the origin holds a handle
HANDLE_INSET = 0.03  # a handle grasp closes this far in from the handle's tip
FINGER_MARGIN = 0.01  # a finger passes another object with this much room
FINGER_HALF = 0.012  # an open finger is this thick (half), with a margin
SUPPORT_CLEARANCE = 0.005  # a grasp point stays this far above the lowest the hand may go
LONG_SIDE_TURN = 30.0  # degrees of wrist turn saved that make a tight-budget grasp close along the long side
# The Panda hand above its fingers: its underside is PALM_ABOVE over the grasp point, and it reaches
# PALM_ALONG either side of it along the closing direction and PALM_ACROSS across. A neighbour taller
# than the palm's underside, inside that footprint, meets the palm before the fingers reach the grasp
# (and pushes the hand off it): such a grasp slides along the object until the palm clears (`palm_slide`).
PALM_ABOVE = 0.06
PALM_ALONG = 0.10
PALM_ACROSS = 0.035
ROUND = 1.15  # a footprint at most this many times longer than wide is taken for round (a can)
TALL = 0.8  # ... and one standing this many times as high as wide, for a closed can rather than a bowl
CHORD_GAP = 0.072  # a chord grasp closes the fingers to this gap (they open to 0.08 m) ...
CHORD_ANGLE = 45.0  # ... where the side meets the closing line at no more than this angle
PAD_HALF = 0.005  # a finger pad's inner edge touches a curved side first: the pad centre lies this further out
SLIDE_STEP = 0.005  # a grasp whose palm would land on a neighbour slides along the object's long side ...
END_INSET = 0.012  # ... by up to its half-length less this (the fingers stay on the object)


@dataclass
class Grasp:
    point: np.ndarray
    yaw: float
    rim: bool
    closing: np.ndarray  # the horizontal direction the fingers close along


@dataclass(frozen=True)
class Ask:
    """What a grasp is for, where that changes it: `along` metres from the box centre along the long axis
    (toward the point `toward`, when given: a tool held by its tail, a ring by its handle), `dz` higher or
    lower, a hand yaw that stays in the wrist's range once the object is turned to `final_yaw` (an
    insertion), and, under a tight step budget (`least_turn`), the hold that turns the wrist least."""

    along: float = 0.0
    dz: float = 0.0
    toward: np.ndarray | None = None
    final_yaw: float | None = None
    least_turn: bool = False


def plan_grasp(world: World, name: str, attempt: int = 0, ask: Ask = Ask()) -> Grasp:
    """Where and how to grasp `name` on try `attempt` (0 first): the first clear candidate, in turn.

    Candidates, best first: across the narrow side where it fits between the fingers (a retry
    goes 1 cm lower); else, for a tall round object a little too wide (a big can), on a chord either
    side of its centre; then on the handle, where the object has one, then on the rim, starting
    from the side facing the robot and going a quarter turn at a time. A candidate whose open
    fingers would come down on another object is passed over while a clear one remains.
    """
    if 2 * world.box(name).horizontal_extents()[3] <= GRIP_WIDTH:
        return narrow_grasp(world, name, attempt, ask)
    candidates = grasp_candidates(world, name)
    clear = [grasp for grasp in candidates if fingers_clear(world, name, grasp)]
    pool = clear or candidates
    return pool[attempt % len(pool)] if len(pool) > 1 else pool[0]


def narrow_grasp(world: World, name: str, attempt: int = 0, ask: Ask = Ask()) -> Grasp:
    """Across the narrow side (the object fits between the fingers), the pads `FINGER_DEPTH` below its
    top (at its centre when it is lower), a retry 1 cm lower; slid along the long side where the palm
    would come down on a taller neighbour. Of the yaws that close across it, the one nearest the reset
    yaw (the wrist's range is centred there) whose fingers land on nothing, counting the yaw the hand
    will have once the object is turned to `final_yaw`. An object small both ways is held along its
    long side where the fingers would land on a neighbour across the short one, and, under a tight step
    budget (`least_turn`: a turn costs steps), where that turns the wrist 30° less."""
    box = world.box(name)
    long_dir, long_half, short_dir, _ = box.horizontal_extents()
    if ask.toward is not None and float(np.dot(long_dir[:2], (ask.toward - box.center)[:2])) < 0:
        long_dir = -long_dir
    point = box.center + long_dir * ask.along
    point[2] = max(float(box.center[2]), box.top - FINGER_DEPTH) + ask.dz - 0.01 * (attempt % 3)
    point[2] = max(float(point[2]), world.support_height() + SUPPORT_CLEARANCE, box.bottom + 0.01)
    if ask.along == 0.0:
        point[:2] += palm_slide(world, name, point, short_dir, long_dir, long_half) * long_dir[:2]
    sides = [short_dir] + ([long_dir] if 2 * long_half <= GRIP_WIDTH else [])
    object_yaw = yaw_of(box.axes[:, 0])

    def cost(yaw: float, side: np.ndarray) -> tuple[int, bool, float]:
        """Fingers on a neighbour first, then the long side (only where it must), then the wrist's turn."""
        final = ask.final_yaw
        later = 0.0 if final is None else abs(wrap(final + yaw - object_yaw - world.reset_yaw))
        long = side is not short_dir
        turn = abs(wrap(yaw - world.reset_yaw)) + later + (LONG_SIDE_TURN if long and ask.least_turn else 0.0)
        return fingers_blocked(world, name, point, yaw), long and not ask.least_turn, turn

    options = [(wrap(yaw_of(d) - world.closing_offset + k * 180.0), d) for d in sides for k in (0, 1)]
    yaw, side = min(options, key=lambda option: cost(*option))
    return Grasp(point, yaw, False, side)


def grasp_candidates(world: World, name: str) -> list[Grasp]:
    """The grasps of an object too wide to hold across: on chords, by its handle, on its rim."""
    box = world.box(name)
    long_dir, long_half, _, short_half = box.horizontal_extents()
    center = box.center.copy()
    candidates = _chord_grasps(world, name, long_half, short_half)
    handle = _handle_grasp(world, name, long_dir, long_half)
    if handle is not None:
        candidates.append(handle)
        center[:2] = world.pos(name)[:2]  # the body (and its rim) is centred on the origin
    # The side facing the robot first: reached without the arm crossing the object, at a natural yaw.
    toward = unit(np.array([*(world.base[:2] - center[:2]), 0.0]))
    for quarter in range(4):
        angle = math.radians(90.0 * quarter)
        radial = np.array([toward[0] * math.cos(angle) - toward[1] * math.sin(angle),
                           toward[0] * math.sin(angle) + toward[1] * math.cos(angle), 0.0])  # fmt: skip
        point = center + radial * (short_half - RIM_INSET)
        point[2] = max(box.top - 0.015, world.support_height() + SUPPORT_CLEARANCE)
        candidates.append(Grasp(point, world.closing_yaw(radial), True, radial))
    return candidates


def _chord_grasps(world: World, name: str, long_half: float, short_half: float) -> list[Grasp]:
    """Grasps on a chord of a round object a little too wide to hold across (a big can), or none.

    The fingers close along the line to the robot, offset across it to where the can is `CHORD_GAP`
    wide: each pad then presses the curved side at an angle to the closing line, and holds while
    that angle stays inside the friction cone (45° for MuJoCo's default friction of 1; a 9.4 cm can
    pinched to 7.2 cm: 40°). A footprint no longer than `ROUND` times its width counts as round, and
    one standing at least `TALL` times as high as wide as closed (a can; a bowl is low and open, and
    held on its rim). Either side of the centre is a candidate (a retry takes the other).
    """
    radius, box = short_half, world.box(name)
    if long_half > ROUND * short_half or radius <= CHORD_GAP / 2 or box.top - box.bottom < TALL * 2 * radius:
        return []
    contact = math.sqrt(radius**2 - (CHORD_GAP / 2) ** 2)
    if contact / radius > math.sin(math.radians(CHORD_ANGLE)):
        return []
    closing = unit(np.array([*(world.base[:2] - box.center[:2]), 0.0]))
    across = np.array([-closing[1], closing[0], 0.0])
    z = max(box.top - FINGER_DEPTH, world.support_height() + SUPPORT_CLEARANCE, box.bottom + 0.01)
    grasps = []
    for side in (1.0, -1.0):
        point = box.center + side * across * (contact + PAD_HALF)
        point[2] = z
        grasps.append(Grasp(point, world.closing_yaw(closing), False, closing))
    return grasps


def _handle_grasp(world: World, name: str, long_dir: np.ndarray, long_half: float) -> Grasp | None:
    """A grasp on the handle of an object too wide to hold (a frying pan, a moka pot), or None.

    The rule: an object's origin sits at the centre of its body, so a collision box reaching
    well past the origin along its long axis (by a fifth of its half-length or more) holds a
    handle at that far end. The fingers close across the handle, `HANDLE_INSET` in from its tip,
    just under the box top.
    """
    box = world.box(name)
    reach = float(np.dot(box.center[:2] - world.pos(name)[:2], long_dir[:2]))
    if abs(reach) < HANDLE_OFFSET * long_half:
        return None
    outward = long_dir * math.copysign(1.0, reach)
    point = box.center + outward * (long_half - HANDLE_INSET)
    point[2] = max(box.top - 0.015, world.support_height() + SUPPORT_CLEARANCE)
    across = np.array([-outward[1], outward[0], 0.0])
    return Grasp(point, world.closing_yaw(across), False, across)


def fingers_clear(world: World, name: str, grasp: Grasp) -> bool:
    """Whether the open fingers, lowered onto the grasp point, stay out of every other object's box."""
    for sign in (-1.0, 1.0):
        finger = grasp.point + sign * grasp.closing * FINGER_REACH
        for other in world.objects():
            if other == name or not world.has(other):
                continue
            box = world.box(other)
            for lift in (0.0, 0.03):
                local = box.axes.T @ (finger + np.array([0.0, 0.0, lift]) - box.center)
                if np.all(np.abs(local) <= box.half + FINGER_MARGIN):
                    return False
    return True


def palm_clear(world: World, name: str, point: np.ndarray, closing: np.ndarray) -> bool:
    """Whether the hand above the fingers, lowered onto `point`, stays off every other object that
    stands taller than its underside: the hand's footprint and the object's, as rectangles, are
    apart along one of their four sides' directions."""
    across = np.array([-closing[1], closing[0], 0.0])
    for other in world.objects():
        if other == name or not world.has(other):
            continue
        box = world.box(other)
        if box.top < float(point[2]) + PALM_ABOVE:
            continue
        long_dir, long_half, short_dir, short_half = box.horizontal_extents()
        gap = box.center - point
        for axis in (closing, across, long_dir, short_dir):
            reach = (
                PALM_ALONG * abs(float(np.dot(axis[:2], closing[:2])))
                + PALM_ACROSS * abs(float(np.dot(axis[:2], across[:2])))
                + long_half * abs(float(np.dot(axis[:2], long_dir[:2])))
                + short_half * abs(float(np.dot(axis[:2], short_dir[:2])))
            )
            if abs(float(np.dot(gap[:2], axis[:2]))) > reach:
                break  # apart along this direction
        else:
            return False
    return True


def palm_slide(
    world: World, name: str, point: np.ndarray, closing: np.ndarray, long_dir: np.ndarray, long_half: float
) -> float:
    """How far to slide a grasp across the narrow side along the object's long side so that the hand
    clears its neighbours: 0 where it already does; else the smallest slide, either way, that keeps
    the fingers `END_INSET` in from the object's ends; 0 where none does."""
    if palm_clear(world, name, point, closing):
        return 0.0
    steps = int(max(long_half - END_INSET, 0.0) / SLIDE_STEP)
    for k in range(1, steps + 1):
        for slide in (k * SLIDE_STEP, -k * SLIDE_STEP):
            moved = point.copy()
            moved[:2] += slide * long_dir[:2]
            if palm_clear(world, name, moved, closing):
                return slide
    return 0.0


def fingers_blocked(world: World, name: str, point: np.ndarray, yaw: float) -> int:
    """How many of the two open fingers, coming down at `point` with the hand at `yaw`, would land on
    another object (its box, grown by a finger's half-thickness, at the fingers' heights)."""
    along = world.closing_direction(yaw)
    blocked = 0
    for sign in (1.0, -1.0):
        finger = point + sign * along * FINGER_REACH
        for other in world.objects():
            if other == name or not world.has(other):
                continue
            box = world.box(other)
            if box.bottom > float(point[2]) + 0.05 or box.top < float(point[2]) - 0.01:
                continue  # above the fingers (they are about 5 cm long) or below them
            local = box.axes.T @ (np.array([finger[0], finger[1], box.center[2]]) - box.center)
            if np.all(np.abs(local[:2]) <= box.half[:2] + FINGER_HALF):
                blocked += 1
                break
    return blocked


def held(world: World, name: str, rested_top: float, rise: float) -> bool:
    """Whether the hand holds the object: what the state says, where it says it (``is_grasped``); else
    the object's box is at the hand and its top rose more than `rise` above `rested_top` (a bar held by
    one end rises only there) — with fingers that read closed on nothing (within `EMPTY_MARGIN` of the
    closed-empty reading), more than `HELD_RISE_FINGERS_CLOSED` (what they hold is thinner than that
    margin: a bowl's rim)."""
    if "is_grasped" in world.state:
        return bool(world.state["is_grasped"])
    if closed_on_nothing(world):  # ... unless it went up with the hand all the same (a thin rim)
        rise = max(rise, HELD_RISE_FINGERS_CLOSED)
    box = world.box(name)
    near = float(np.linalg.norm(box.center - world.hand)) <= float(np.max(box.half)) + HELD_REACH
    return near and box.top - rested_top > rise


def closed_on_nothing(world: World) -> bool:
    """Whether the fingers read closed on nothing (within `EMPTY_MARGIN` of the closed-empty reading)."""
    return world.gripper_gap() <= (world.action.gripper_closed_empty or 0.0) + EMPTY_MARGIN
