"""Pushing an object along the table to a goal point: the one push of the library.

The closed fingers start just behind the object on the line from it to the goal, low enough to
meet its side, and push it through; each push is re-aimed from where the object got to (a pull is
a push from the far side). Where a fixture stands behind the object, the push goes in two legs
along the world axes, or, where nothing can get behind it, presses down into it and drags it (a
plate pushed toward a cabinet's side). A push under a tight step budget (`direct`) is one straight
stroke per call, aimed by what earlier tries taught (`Lessons.aim_deg`, `reach`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from faea.contract.skills import FailureReason
from faea.skills import Chain, move
from faea.skills.constants import CLOSED, OPEN, TRANSIT_ANGLE, careful_close_steps
from faea.skills.failure import Failure
from faea.skills.grasping import palm_clear
from faea.skills.handling import PUSH_CLEAR, flat, rise_first, timed, turned
from faea.skills.lessons import Lessons
from faea.skills.world import World, reach_along, unit, wrap, yaw_of

DRAG_PACE = 0.03  # a drag moves the pressing fingers this far per waypoint (not at the controller's full speed)
STUCK = 0.005  # a push that moved the object less than this left it where it was
SIDE_PUSH = 0.05  # ... and the next pushes it this far across the line to its goal
DRAG_PIECES = 16  # ... in at most this many waypoints: with the approach, one step call (20 waypoints at most)
Point = Callable[[World], np.ndarray]


@dataclass
class Push:
    """Slide an object along the table until its centre is within `tolerance` of `where(world)`."""

    name: str
    where: Point
    tolerance: float = 0.015
    pushes: int = 5
    direct: bool = False  # one straight stroke per call (a tight step budget), aimed by the lessons
    lessons: Lessons = field(default_factory=Lessons)
    failed: Failure | None = None
    done: int = 0
    legs: list[np.ndarray] | None = None
    start: np.ndarray | None = None
    last: np.ndarray | None = None  # the box centre before the last push
    sideways: bool = False  # the last push went across the line to the goal
    side: float = 1.0

    def _legs(self, world: World, goal: np.ndarray) -> list[np.ndarray]:
        """Straight to the goal, or (where the hand could not get behind the object because a fixture
        stands there) in two legs along the world axes, whichever order keeps the hand free."""
        center = world.box(self.name).center
        if not self._start_blocked(world, center, goal):
            return [goal]
        for corner in (np.array([goal[0], center[1], 0.0]), np.array([center[0], goal[1], 0.0])):
            if not self._start_blocked(world, center, corner) and not self._start_blocked(world, corner, goal):
                return [corner, goal]
        return [goal]

    def _start_blocked(self, world: World, center: np.ndarray, goal: np.ndarray) -> bool:
        direction = unit(np.array([goal[0] - center[0], goal[1] - center[1], 0.0]))
        start = center[:2] - direction[:2] * (reach_along(world, self.name, direction) + PUSH_CLEAR)
        return world.fixture_at(start)

    def next_move(self, world: World) -> Chain | None:
        if self.legs is None:
            self.legs = self._legs(world, self.where(world))
        goal = self.legs[0] if len(self.legs) > 1 else self.where(world)
        center = world.box(self.name).center
        offset = np.array([goal[0] - center[0], goal[1] - center[1], 0.0])
        if float(np.linalg.norm(offset)) <= self.tolerance:
            if len(self.legs) > 1:
                self.legs.pop(0)
                return self.next_move(world)
            return None
        if self.done >= self.pushes:
            detail = (
                f"{self.name} ended {np.linalg.norm(offset):.3f} m from where it should go after {self.done} pushes"
            )
            self.failed = Failure(FailureReason.OFF_TARGET, detail, self.name)
            return None
        if self.start is None:
            self.start = center.copy()
        self.done += 1
        if self.direct:
            return self._stroke(world, goal)
        if self._start_blocked(world, center, goal):
            return self._drag(world, center, goal)
        return self._aimed(world, center, goal, unit(offset))

    def _aimed(self, world: World, center: np.ndarray, goal: np.ndarray, direction: np.ndarray) -> Chain:
        """Straight at the goal; where the last push left an object a joint holds where it was (a point on
        a dial pushed at its axis), across that line instead (`SIDE_PUSH`), the other way where that stuck too."""
        stuck = self.last is not None and float(np.linalg.norm((center - self.last)[:2])) < STUCK
        self.last = center.copy()
        if not stuck or world.graspable(self.name):
            self.sideways = False
            return self._push(world, center, goal, direction)
        if self.sideways:
            self.side = -self.side
        self.sideways = True
        across = turned(direction, 90.0 * self.side)
        return self._push(world, center, center + across * SIDE_PUSH, across)

    def _push(self, world: World, center: np.ndarray, goal: np.ndarray, direction: np.ndarray) -> Chain:
        """Over the start, down beside the object, through to just short of the goal, and up."""
        reach = reach_along(world, self.name, direction)
        box = world.box(self.name)
        z = max(world.support_height(), box.bottom + min(0.02, (box.top - box.bottom) / 2))
        start = np.array([*(center[:2] - direction[:2] * (reach + PUSH_CLEAR)), z])
        end = np.array([*(goal[:2] - direction[:2] * (reach + 0.012)), z])
        hover = max(float(world.hand[2]), box.top + 0.06)
        orientation = world.down(world.closing_yaw(np.cross([0.0, 0.0, 1.0], direction)))
        return [
            move(world.clip(np.array([*world.hand[:2], hover])), CLOSED, 40, 0.02),
            move(world.clip(np.array([*start[:2], hover])), CLOSED, 80, 0.01, orientation, TRANSIT_ANGLE),
            move(world.clip(start), CLOSED, 60, 0.006, orientation),
            move(world.clip(end), CLOSED, 120, 0.005, orientation),
            move(world.clip(end + np.array([0.0, 0.0, 0.05])), CLOSED, 30, 0.01, orientation),
        ]

    def _stroke(self, world: World, goal: np.ndarray) -> Chain:
        """One straight stroke (a tight step budget): behind it, low at three quarters of its centre's
        height, through to where its centre meets the goal, turned and lengthened by the lessons."""
        box = world.box(self.name)
        direction = turned(flat(goal - box.center), self.lessons.aim_deg if self.done == 1 else 0.0)
        back = reach_along(world, self.name, direction) + PUSH_CLEAR
        z = max(world.support_height(), box.bottom + 0.75 * (box.center[2] - box.bottom))
        behind = np.array([*(box.center[:2] - direction[:2] * back), z])
        end = np.array([*(goal[:2] - direction[:2] * (back - PUSH_CLEAR - self.lessons.reach)), z])
        hover = np.array([*behind[:2], box.top + 0.02])
        return timed(world, [
            *rise_first(world, float(hover[2]), CLOSED),
            move(world.clip(hover), CLOSED, 40, 0.015),
            move(world.clip(behind), CLOSED, 20, 0.008),
            move(world.clip(end), CLOSED, 40, 0.01),
        ])  # fmt: skip

    def _drag(self, world: World, center: np.ndarray, goal: np.ndarray) -> Chain:
        """Where nothing can get behind it: press the closed fingers down into it as low as the
        workspace lets them (onto a plate's floor, inside its rim) and drag it along `DRAG_PACE` per
        waypoint. Pressed on its top and dragged at the controller's full speed, the fingers ride up
        over a low rim and leave the object behind (a plate moved about a centimetre per drag so)."""
        box = world.box(self.name)
        press = np.array([center[0], center[1], max(world.support_height(), box.bottom + 0.003)])
        hover = max(float(world.hand[2]), box.top + 0.06)
        end = np.array([goal[0], goal[1], press[2]])
        pieces = min(DRAG_PIECES, max(1, int(np.ceil(float(np.linalg.norm(end - press)) / DRAG_PACE))))
        drag = [move(world.clip(press + (end - press) * (k + 1) / pieces), CLOSED, 15, 0.01) for k in range(pieces)]
        # The hand turned so that its palm comes down clear of the fixture that blocks the push (the
        # palm reaches `PALM_ALONG` either side along the closing direction: a fixture a few
        # centimetres beyond the object's edge lies under it at the reset yaw, not a quarter turn off).
        yaws = [wrap(world.reset_yaw + turn) for turn in (0.0, 90.0, -90.0)]
        yaw = next((y for y in yaws if palm_clear(world, self.name, press, world.closing_direction(y))), yaws[0])
        orientation = world.down(yaw)
        return [
            move(world.clip(np.array([*world.hand[:2], hover])), CLOSED, 40, 0.02),
            move(world.clip(np.array([*press[:2], hover])), CLOSED, 80, 0.01, orientation, TRANSIT_ANGLE),
            move(world.clip(press), CLOSED, 40, None, orientation),
            *drag,
            move(world.clip(end + np.array([0.0, 0.0, 0.06])), CLOSED, 30, 0.01),
        ]

    def reflect(self, world: World, lessons: Lessons) -> None:
        """The object went off the line or stopped short: turn the aim by the miss, reach further; one a
        joint holds that the push did not bring there is gripped and pulled next time (`Pull`)."""
        if not world.graspable(self.name) and not self.direct:
            lessons.grip_instead ^= {self.name}
            lessons.notes.append(f"push: {self.name} did not get there; next: the other way of moving it")
            return
        if self.start is None:
            return
        goal = self.where(world)
        wanted, got = goal - self.start, world.box(self.name).center - self.start
        miss = wrap(yaw_of(wanted) - yaw_of(got)) if float(np.linalg.norm(got[:2])) > 0.02 else 0.0
        lessons.aim_deg += float(np.clip(miss, -15.0, 15.0))
        short = float(np.linalg.norm(wanted[:2])) - float(np.dot(got[:2], flat(wanted)[:2]))
        if short > 0:
            lessons.reach += min(short, 0.05)
        lessons.notes.append(f"push: aim {lessons.aim_deg:+.1f}°, reach {lessons.reach:+.3f} m")


@dataclass
class Piecewise:
    """A skill that moves `name` to a goal point, `where(world)`, in at most `pieces` calls, ending within
    `tolerance` (`Drive`, `Pull`, `faea.skills.jointed.Swing`); `to_go` counts the pieces."""

    name: str
    where: Point
    tolerance: float = 0.01
    pieces: int = 12
    failed: Failure | None = None
    done: int = 0


def to_go(skill: Piecewise, world: World) -> tuple[np.ndarray, float] | None:
    """The offset and distance still to go for a piece of `skill`, counting it; None once the object is
    there, or (with `failed` set) once the pieces are spent."""
    offset = skill.where(world) - world.pos(skill.name)
    distance = float(np.linalg.norm(offset))
    if distance <= skill.tolerance:
        return None
    if skill.done >= skill.pieces:
        detail = f"{skill.name} ended {distance:.3f} m from where it should go after {skill.done} pieces"
        skill.failed = Failure(FailureReason.OFF_TARGET, detail, skill.name)
        return None
    skill.done += 1
    return offset, distance


DRIVE_PIECE = 0.04  # a drive moves the object this far along the line to its goal per call
FIST = 0.012  # the closed fingers press from this far beyond the object's face (their half-thickness)
FRONT = 0.06  # a drive from below comes in from this far in front of the object (toward the robot)


@dataclass
class Drive(Piecewise):
    """Press an object held up by a joint (a button, a handle, a lever) up or down to a goal point: the
    closed fingers set against it on the line to the goal (above it to press it down; below it, come
    at from the robot's side, to lift it), pushed on in pieces, each re-aimed from where it got to
    (a lever's path bends)."""

    def next_move(self, world: World) -> Chain | None:
        left = to_go(self, world)
        if left is None:
            return None
        offset, distance = left
        direction = offset / distance
        half = world.box(self.name).half
        behind = float(np.sum(np.abs(direction) * half)) + FIST
        contact = world.pos(self.name) - direction * behind
        end = contact + direction * min(DRIVE_PIECE, distance + self.tolerance)
        return [*set_against(world, self.name, contact, direction), move(world.clip(end), CLOSED, 30, 0.005)]


def set_against(world: World, name: str, contact: np.ndarray, direction: np.ndarray) -> Chain:
    """The closed fingers to `contact`, beside a part held up by a joint, ready to move it along `direction`:
    to press it down, from straight above; to lift it or move it sideways, in from the robot's side at
    the contact's height (`FRONT`), clear of what the part hangs from. Nothing where they are there already."""
    if float(np.linalg.norm(world.hand - contact)) <= 0.02:
        return []
    high = max(float(world.hand[2]), float(contact[2]) + 0.06, world.box(name).top + 0.05)
    if direction[2] < -0.5:  # pressing down: from straight above
        return [
            *rise_first(world, high, CLOSED),
            move(world.clip(np.array([*contact[:2], high])), CLOSED, 60, 0.01),
            move(world.clip(contact), CLOSED, 40, 0.005),
        ]
    toward = unit(np.array([*(world.base[:2] - contact[:2]), 0.0]))
    front = contact + toward * FRONT
    return [
        *rise_first(world, high, CLOSED),
        move(world.clip(np.array([*front[:2], high])), CLOSED, 60, 0.01),
        move(world.clip(front), CLOSED, 40, 0.008),
        move(world.clip(contact), CLOSED, 30, 0.005),
    ]


PULL_PIECE = 0.04  # a pull drags the gripped object this far along the line to its goal per call


@dataclass
class Pull(Piecewise):
    """Pull an object fixed to a joint (a handle, a plate in its slot) toward the robot, to a goal point:
    what is pulled is gripped, not pushed from beyond it (where the fixture stands): the open fingers come
    down around it, close, and drag it on in pieces, each re-aimed from where it got to; then let go."""

    pieces: int = 10
    gripped: bool = False
    grip_at_point: bool = False  # by the point reported for it (a handle's end), not its box's centre

    def next_move(self, world: World) -> Chain | None:
        left = to_go(self, world)
        if left is None:
            arrived = self.failed is None and self.gripped
            return self._let_go(world, world.hand + np.array([0.0, 0.0, 0.06])) if arrived else None
        offset, distance = left
        step = offset / distance * min(PULL_PIECE, distance + self.tolerance / 2)
        grip_at = world.pos(self.name) if self.grip_at_point else world.box(self.name).center
        if not self.gripped:
            self.gripped = True
            above = np.array([*grip_at[:2], max(float(world.hand[2]), world.box(self.name).top + 0.06)])
            return [
                *rise_first(world, float(above[2]), OPEN),
                move(world.clip(above), OPEN, 60, 0.01),
                move(world.clip(grip_at), OPEN, 40, 0.006),
                move(world.clip(grip_at), CLOSED, careful_close_steps(world.action)),
                move(world.clip(grip_at + step), CLOSED, 30, 0.006),  # on from where it was gripped
            ]
        return [move(world.clip(world.hand + step), CLOSED, 30, 0.006)]

    def reflect(self, world: World, lessons: Lessons) -> None:
        """Gripped and pulled, it did not get there: pushed next time."""
        lessons.grip_instead ^= {self.name}
        lessons.notes.append(f"pull: {self.name} did not get there; next: the other way of moving it")

    def _let_go(self, world: World, up: np.ndarray) -> Chain:
        self.gripped = False
        return [
            move(world.clip(world.hand), OPEN, careful_close_steps(world.action)),
            move(world.clip(up), OPEN, 30, 0.01),
        ]
