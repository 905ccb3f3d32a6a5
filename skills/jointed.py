"""Parts a joint holds, moved to a goal point the way their joint lets them (reset lists the joint).

A part on a horizontal hinge (a lever, a lock's latch) turns until its point is at the goal. Such a
part goes up or down on a circle about the hinge's axis (reset lists its joint: the axis and a point
of it), so a push along the straight line to the goal meets it at a slant and, once the part
has turned past the chord, pushes it into its own axis. Instead the closed fingers are set against the
part on the side its way round leaves from, at the point's distance from the axis, and carried round
the axis: `SWING_PIECE` of the turn per call, in waypoints on the circle, each piece re-aimed from
where the point got to.

A part on an upright slide, held low (nothing under it to lift it by), goes only up and down its
line: it is gripped and lifted to the point of the line nearest its goal (`lifted_along_slide`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from faea.contract.rotations import axis_angle_matrix
from faea.skills import Chain, move
from faea.skills.constants import CLOSED
from faea.skills.pushing import FIST, Piecewise, Point, set_against, to_go
from faea.skills.world import World, unit

SWING_PIECE = math.radians(30.0)  # a call turns the part at most this far
SWING_WAYPOINT = math.radians(6.0)  # ... with the fingers on waypoints this far apart round the circle
SWING_LEAD = math.radians(15.0)  # the fingers go this much further round than the point must (it lags them)
FACING = 0.7  # an axis this much along the way to the robot is that of a part on a face looking at it
VERTICAL = 0.7  # this much along z is steep: a goal so far above or below a part (pressed or lifted), an upright slide
HORIZONTAL = 0.5  # a hinge whose axis is tilted less than this from the table (its z component) is horizontal


def horizontal_hinge(world: World, name: str) -> str | None:
    """The horizontal hinge that holds `name`'s part, as reset lists it, if there is one."""
    for joint, entry in world.joints().items():
        hinged = entry.of == name and entry.type == "hinge" and entry.anchor is not None
        if hinged and entry.axis is not None and abs(float(entry.axis[2])) < HORIZONTAL:
            return joint
    return None


def held_up(world: World, name: str) -> bool:
    """Whether a not graspable object is held up by a joint: its bottom well above the lowest the hand goes."""
    return not world.graspable(name) and world.box(name).bottom > world.support_height() + 0.02


def lifted_along_slide(world: World, name: str, goal: Point) -> Point | None:
    """For a part a vertical slide holds low (nothing under it to lift it by) whose goal is above it: the
    point of the slide's line nearest the goal (the part goes nowhere else); else None."""
    if world.graspable(name) or held_up(world, name):
        return None
    for entry in world.joints().values():
        if entry.of != name or entry.type != "slide" or entry.axis is None:
            continue
        axis = unit(np.asarray(entry.axis, dtype=float))
        if abs(float(axis[2])) > VERTICAL and float(goal(world)[2]) > float(world.pos(name)[2]):
            start = world.at_reset().pos(name)
            return lambda w: start + float(np.dot(goal(w) - start, axis)) * axis
    return None


def _arm(offset: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """`offset` from the axis, without its part along the axis."""
    return offset - float(np.dot(offset, axis)) * axis


def _thickness(world: World, name: str, axis: np.ndarray, anchor: np.ndarray, handle: Sequence[float] | None) -> float:
    """Half the part's thickness across its swing: its box at reset, along the way its point went from
    there (the part turns as one, so that is its thickness along the way round at any turn)."""
    rested = world.at_reset()
    start = np.asarray(handle, dtype=float) if handle is not None else rested.pos(name)
    return rested.box(name).reach(unit(np.cross(axis, _arm(start - anchor, axis))))


def _off_the_mount(world: World, name: str, axis: np.ndarray) -> np.ndarray:
    """Where the axis points at the robot (a latch on a face that looks at it): the part's half-width along
    the axis toward the robot, so that the fingers press the part's near half, clear of the face."""
    toward = unit(np.array([*(world.base[:2] - world.pos(name)[:2]), 0.0]))
    facing = float(np.dot(axis, toward))
    if abs(facing) < FACING:
        return np.zeros(3)
    return axis * np.sign(facing) * world.at_reset().box(name).reach(axis)


@dataclass(kw_only=True)
class Swing(Piecewise):
    """Turn `name`'s part about its hinge `joint` until its point is within `tolerance` of `where(world)`."""

    joint: str
    pieces: int = 8

    def next_move(self, world: World) -> Chain | None:
        if to_go(self, world) is None:
            return None
        entry = world.joints()[self.joint]
        axis = unit(np.asarray(entry.axis, dtype=float))
        anchor = np.asarray(entry.anchor, dtype=float)
        point = world.pos(self.name)
        arm, goal_arm = _arm(point - anchor, axis), _arm(self.where(world) - anchor, axis)
        turn = math.atan2(float(np.dot(axis, np.cross(arm, goal_arm))), float(np.dot(arm, goal_arm)))
        piece = float(np.clip(turn, -SWING_PIECE, SWING_PIECE))
        sign = 1.0 if turn >= 0 else -1.0
        tangent = unit(np.cross(axis, arm)) * sign  # where the point goes as the part turns toward the goal
        contact = point - tangent * (_thickness(world, self.name, axis, anchor, entry.handle_pos) + FIST)
        contact += _off_the_mount(world, self.name, axis)
        segments = set_against(world, self.name, contact, tangent)
        lead = piece + sign * SWING_LEAD
        count = max(1, math.ceil(abs(lead) / SWING_WAYPOINT))
        for k in range(1, count + 1):
            turned = anchor + axis_angle_matrix(axis * lead * k / count) @ (contact - anchor)
            segments.append(move(world.clip(turned), CLOSED, 15, 0.006))
        return segments
