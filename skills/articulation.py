"""Skills for articulated things (drawers, doors, knobs), from the joints `reset` describes.

A joint's entry gives its type (slide or hinge), range, the ranges that count as open/closed or
on/off, its world axis (and a hinge's anchor), its handle at reset and the direction the handle
goes when opening. The handle's position now follows from the joint's position in the state:
a slide moves it along the axis, a hinge turns it about the axis through the anchor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from faea.contract.results import STATE_RESOLUTION, JointGeometry
from faea.contract.rotations import axis_angle_matrix
from faea.contract.skills import FailureReason
from faea.skills import Chain, move
from faea.skills.constants import CLOSED, OPEN, TRANSIT_ANGLE, careful_close_steps
from faea.skills.failure import Failure
from faea.skills.phases import JointPhase, Step, TurnPhase, idle
from faea.skills.world import World, unit, wrap

PUSH_BEHIND = 0.05  # a push starts this far behind a drawer's or door's handle, on its path
PUSH_TILT = 1.0  # a slide's push points the fingers this much down per unit along the push (45°)
PUSH_BEHIND_KNOB = 0.02  # ... and this close behind a knob's


def joint(world: World, name: str) -> JointGeometry:
    return world.joints()[name]


def joints_of(world: World, thing: str) -> list[str]:
    """The joints a goal names: a region's own (`regions.<r>.joints`), or every joint of an object."""
    region = world.regions().get(thing)
    if region is not None and region.joints:
        return list(region.joints)
    return [j for j, entry in world.joints().items() if entry.of == thing]


def qpos(world: World, name: str) -> float:
    return float(world.state[f"{name}_qpos"])


def handle_now(world: World, name: str) -> np.ndarray:
    """Where the joint's handle is now, from its reset position and the joint's travel since."""
    entry = joint(world, name)
    travel = qpos(world, name) - float(world.opening.state[f"{name}_qpos"])
    handle = np.asarray(entry.handle_pos, dtype=float)
    axis = np.asarray(entry.axis, dtype=float)
    if entry.type == "slide":
        return handle + travel * axis
    anchor = np.asarray(entry.anchor, dtype=float)
    return anchor + axis_angle_matrix(axis * travel) @ (handle - anchor)


def checked_range(entry: JointGeometry, state: str) -> tuple[float, float]:
    """The range LIBERO's check tests for `state`; a side it leaves open (null) is infinite."""
    low, high = getattr(entry, state)
    return (-np.inf if low is None else float(low), np.inf if high is None else float(high))


OPEN_SIDE_AIM = 0.1  # for a joint with no limit, an open-sided range is aimed at this far past its bound


def aim_range(entry: JointGeometry, state: str) -> tuple[float, float]:
    """The part of the checked range a skill aims into: an open side ends at the joint's limit
    (a microwave is closed for any angle above -0.005 rad; aim between that and the limit at 0)."""
    low, high = checked_range(entry, state)
    limit_low, limit_high = (float(v) for v in entry.range or (-np.inf, np.inf))
    low, high = max(low, limit_low), min(high, limit_high)
    if np.isinf(low):
        low = high - OPEN_SIDE_AIM
    if np.isinf(high):
        high = low + OPEN_SIDE_AIM
    return low, high


def target_qpos(entry: JointGeometry, state: str, current: float) -> float:
    """Inside the range that counts as `state` ("open", "closed", "on", "off"): its middle when it is
    narrow, else a fifth of the way in from its nearer end (a stove is on from 0.5 to 2.1 rad)."""
    low, high = aim_range(entry, state)
    if high - low <= 0.1:
        return (low + high) / 2.0
    return low + 0.2 * (high - low) if abs(current - low) <= abs(current - high) else high - 0.2 * (high - low)


def is_knob(world: World, name: str) -> bool:
    """A hinge whose handle turns close about its axis (a knob, a switch): pushed, not pulled."""
    entry = joint(world, name)
    if entry.type != "hinge" or entry.handle_pos is None or entry.anchor is None or entry.axis is None:
        return False
    axis = np.asarray(entry.axis, dtype=float)
    arm = np.asarray(entry.handle_pos, dtype=float) - np.asarray(entry.anchor, dtype=float)
    arm -= np.dot(arm, axis) * axis
    return float(np.linalg.norm(arm)) < 0.1


def direction_now(world: World, name: str, toward: str) -> np.ndarray:
    """The (horizontal) direction the handle moves as the joint goes toward `toward`'s range."""
    entry = joint(world, name)
    now = qpos(world, name)
    sign = 1.0 if target_qpos(entry, toward, now) > now else -1.0
    axis = np.asarray(entry.axis, dtype=float)
    if entry.type == "slide":
        direction = sign * axis
    else:
        direction = sign * np.cross(axis, handle_now(world, name) - np.asarray(entry.anchor, dtype=float))
    direction[2] = 0.0
    return unit(direction)


def reached(world: World, name: str, toward: str) -> bool:
    """Surely inside the range LIBERO checks for `toward`, whatever the state's rounding hides (it
    reports 1 mrad, 1 mm): LIBERO's checks are strict (off below 0 rad is not off at 0), so a
    reading equal to a bound may lie a hair outside it and counts as not there yet, while a reading
    a rounding step inside a bound is inside whichever way it was rounded."""
    low, high = checked_range(joint(world, name), toward)
    return low + STATE_RESOLUTION / 2 < qpos(world, name) < high - STATE_RESOLUTION / 2


def facing(world: World, approach: np.ndarray, closing: np.ndarray, other: bool = False) -> list[float] | None:
    """A hand orientation whose fingers point along `approach` and close along `closing`.

    Of the two such orientations (the gripper is symmetric), the one nearer the hand's orientation
    at reset, where the wrist usually stays inside its range; `other` gives the second one (for a
    retry, when the first could not be reached).
    """
    if not world.rotates:
        return None
    from faea.contract.rotations import angle_between, matrix_to_rpy, rpy_to_matrix

    z = approach / np.linalg.norm(approach)
    c = closing - np.dot(closing, z) * z
    c /= np.linalg.norm(c)
    reset = rpy_to_matrix(world.opening.state.get("hand_rpy", [180, 0, 0]))
    options = []
    for sign in (1.0, -1.0):
        x, y = (sign * c, np.cross(z, sign * c)) if world.closing_offset == 0 else (np.cross(sign * c, z), sign * c)
        rotation = np.stack([x, y, z], axis=1)
        options.append((angle_between(rotation, reset), rotation))
    options.sort(key=lambda option: option[0])
    best = options[1 if other else 0][1]
    return [round(float(v), 2) for v in matrix_to_rpy(best)]


TURN_PIECE = 15.0  # degrees the hand turns per piece
TURN_STALL = 0.03  # rad: a piece that turns the knob less than this has lost its grip
KNOB_GRIP_DEPTH = 0.006  # the hand grips a knob this far below its top


@dataclass
class Turn:
    """Turn a knob into its `toward` range: grip it across its bar, at its axis, and turn the hand.

    The hand turns about the vertical through the knob's axis in 15° pieces; a positive joint
    motion is a turn about the joint's axis (counter-clockwise seen from above when it points up).
    Of the two grips across the bar (the gripper is symmetric), the one whose whole turn stays
    nearest the reset yaw keeps the wrist inside its range. A piece that hardly turns the knob has
    lost its grip: the hand lets go, rises and grips again across the bar as it now lies. A knob
    already well inside its range when the skill starts (a stove left on) is left alone.
    """

    name: str
    toward: str
    failed: Failure | None = None
    phase: TurnPhase = TurnPhase.GRIP
    yaw: float = 0.0
    pieces: int = 0
    max_pieces: int = 14
    regrips: int = 0
    max_regrips: int = 2
    last_qpos: float | None = None

    def _sign(self, world: World) -> float:
        """+1 where the hand turns counter-clockwise (seen from above) to bring the knob on."""
        entry = joint(world, self.name)
        now = qpos(world, self.name)
        sign = 1.0 if target_qpos(entry, self.toward, now) > now else -1.0
        return sign * (1.0 if float(entry.axis[2]) >= 0 else -1.0)

    def _grip_yaw(self, world: World) -> float:
        entry = joint(world, self.name)
        now = qpos(world, self.name)
        axis = np.asarray(entry.axis, dtype=float)
        travel = now - float(world.opening.state[f"{self.name}_qpos"])
        bar = axis_angle_matrix(axis * travel) @ np.asarray(entry.bar or (1.0, 0.0, 0.0), dtype=float)
        nearest = world.closing_yaw(np.cross([0.0, 0.0, 1.0], bar))  # close across the bar
        turn = float(np.degrees(abs(target_qpos(entry, self.toward, now) - now))) * self._sign(world)
        return min((nearest, wrap(nearest + 180.0)), key=lambda y: abs(wrap(y + turn / 2.0 - world.reset_yaw)))

    def next_move(self, world: World) -> Chain | None:
        steps: dict[TurnPhase, Step] = {TurnPhase.GRIP: self._grip, TurnPhase.TURN: self._turn, TurnPhase.DONE: idle}
        return steps[self.phase](world)

    @staticmethod
    def _let_go(world: World) -> Chain:
        up = world.clip(world.hand + np.array([0.0, 0.0, 0.08]))
        return [move(world.clip(world.hand), OPEN, 8), move(up, OPEN, 30, 0.01)]

    def _grip(self, world: World) -> Chain | None:
        """Grip the knob across its bar, at its axis, from above."""
        if self.regrips == 0 and reached(world, self.name, self.toward):
            self.phase = TurnPhase.DONE  # already in its range when the skill starts (a stove left on): left alone
            return None
        entry = joint(world, self.name)
        anchor = np.asarray(entry.anchor, dtype=float)
        top = float(entry.top if entry.top is not None else anchor[2])
        self.yaw = self._grip_yaw(world)
        grip = np.array([anchor[0], anchor[1], top - KNOB_GRIP_DEPTH])
        orientation = world.down(self.yaw)
        self.phase = TurnPhase.TURN
        return [
            move(world.clip(np.array([*world.hand[:2], max(top + 0.08, float(world.hand[2]))])), OPEN, 80, 0.02,
                 orientation, angle_tolerance=15.0),  # turning a half-turn in the air; the descent aligns it to 10°
            move(world.clip(np.array([grip[0], grip[1], top + 0.06])), OPEN, 80, 0.01, orientation),
            move(world.clip(grip), OPEN, 40, 0.004, orientation),
            move(world.clip(grip), CLOSED, careful_close_steps(world.action), None, orientation),
        ]  # fmt: skip

    def _turn(self, world: World) -> Chain | None:
        """A piece of the turn; let go once in the range; let go and grip again where a piece stalled."""
        if reached(world, self.name, self.toward):
            self.phase = TurnPhase.DONE
            return self._let_go(world)
        now = qpos(world, self.name)
        stalled = self.last_qpos is not None and abs(now - self.last_qpos) < TURN_STALL
        if stalled and self.regrips < self.max_regrips:
            self.regrips += 1
            self.phase, self.last_qpos = TurnPhase.GRIP, None
            return self._let_go(world)
        if self.pieces >= self.max_pieces:
            detail = f"{self.name} did not turn into its {self.toward} range (at {now:.3f})"
            self.failed = Failure(FailureReason.JOINT_SHORT, detail, self.name)
            return None
        self.pieces += 1
        self.last_qpos = now
        self.yaw += TURN_PIECE * self._sign(world)
        return [move(world.clip(world.hand), CLOSED, 15, None, world.down(self.yaw))]


@dataclass
class MoveJoint:
    """Bring a joint into its `toward` range: pull by the handle, or push it.

    Pulling (opening a drawer or a door) takes hold of the handle from the front, the fingers
    pointing into the handle and closing across its bar (a drawer's bar runs across its front, a
    door's along its hinge), and pulls along the handle's path in 3 cm pieces, re-aimed each time
    (a door's path is an arc). Pushing (closing, or turning a knob) sets the closed fingers just
    behind the handle on its path and pushes it along, piece by piece.
    """

    name: str
    toward: str  # "open" | "closed" | "on" | "off"
    failed: Failure | None = None
    phase: JointPhase = JointPhase.APPROACH
    pieces: int = 0
    max_pieces: int = 14
    last_direction: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    approaches: int = 0  # approaches made (a lesson from an earlier try starts it higher): odd ones turn the hand
    reapproached: int = 0

    @staticmethod
    def _off_path(world: World, handle: np.ndarray, direction: np.ndarray) -> bool:
        """Whether the hand is more than 3 cm off the line the handle travels along."""
        offset = world.hand - handle
        offset -= np.dot(offset, direction) * direction
        return float(np.linalg.norm(offset)) > 0.03

    def next_move(self, world: World) -> Chain | None:
        steps: dict[JointPhase, Step] = {
            JointPhase.APPROACH: self._approach,
            JointPhase.MOVE: self._move,
            JointPhase.DONE: idle,
        }
        return steps[self.phase](world)

    def _approach(self, world: World) -> Chain | None:
        """Take hold of the handle (to pull), or set the closed fingers behind it (to push)."""
        if self.pieces == 0 and reached(world, self.name, self.toward):
            self.phase = JointPhase.DONE  # already there (opened by an earlier skill, or at reset)
            return None
        if self.pieces >= self.max_pieces:
            return self._short(world)
        pull = self.toward in ("open", "on") and not is_knob(world, self.name)
        direction = self.last_direction = direction_now(world, self.name, self.toward)
        handle = handle_now(world, self.name)
        self.phase = JointPhase.MOVE
        return self._grasp(world, handle, direction) if pull else self._contact(world, handle, direction)

    def _short(self, world: World) -> None:
        detail = f"{self.name} did not reach its {self.toward} range (at {qpos(world, self.name):.3f})"
        self.failed = Failure(FailureReason.JOINT_SHORT, detail, self.name)
        return None

    def _move(self, world: World) -> Chain | None:
        """A piece along the handle's path; once in the range, let go and back off."""
        if reached(world, self.name, self.toward):
            self.phase = JointPhase.DONE  # let go and back off the way the hand came, then up
            away = self.last_direction if self.toward in ("open", "on") else -self.last_direction
            back = world.hand + away * 0.10
            clear = back + np.array([0.0, 0.0, 0.12])
            return [
                move(world.clip(world.hand), OPEN, 6),
                move(world.clip(back), OPEN, 30, 0.01),
                move(world.clip(clear), OPEN, 50, 0.02, world.down(), angle_tolerance=15.0),  # pointing down again
            ]
        if self.pieces >= self.max_pieces:
            return self._short(world)
        pull = self.toward in ("open", "on") and not is_knob(world, self.name)
        direction = self.last_direction = direction_now(world, self.name, self.toward)
        handle = handle_now(world, self.name)
        if not pull and joint(world, self.name).type == "slide" and self._off_path(world, handle, direction):
            self.approaches += 1  # the hand never got behind the handle: push from nowhere does nothing
            self.reapproached += 1
            if self.reapproached > 2:
                detail = f"the hand could not get behind {self.name}'s handle to push it"
                self.failed = Failure(FailureReason.BLOCKED, detail, self.name)
                return None
            return self._contact(world, handle, direction)
        self.pieces += 1
        if pull:
            orientation = self._pull_orientation(world, direction)
            return [move(world.clip(handle + direction * 0.05), CLOSED, 15, 0.005, orientation)]
        if joint(world, self.name).type == "slide":  # straight on: 4 cm further along the slide
            target = world.hand + direction * 0.04
        else:  # round the arc: keep the fingers just behind the handle and push it on
            target = handle - direction * PUSH_BEHIND_KNOB + direction * 0.04
            target[2] = float(world.hand[2])
        return [move(world.clip(target), CLOSED, 15, 0.004, self._push_orientation(world, direction))]

    def _push_orientation(self, world: World, direction: np.ndarray) -> list[float] | None:
        """Fingers pointing along a slide's push and tilted down by `PUSH_TILT` (a drawer's handle
        stands off its front: a hand pointing down would meet the drawer above before this one is
        in), closing sideways so that the hand is at its flattest vertically (a bottom drawer's
        handle is 4 cm off the table; the hand is 20 cm tall along its closing axis); down for a knob."""
        if joint(world, self.name).type == "slide":
            approach = direction - np.array([0.0, 0.0, PUSH_TILT])
            return facing(world, approach, np.cross(direction, [0.0, 0.0, 1.0]), other=self.approaches % 2 == 1)
        return world.down(world.closing_yaw(direction))

    def _pull_orientation(self, world: World, direction: np.ndarray) -> list[float] | None:
        entry = joint(world, self.name)
        bar = np.cross(direction, [0.0, 0.0, 1.0]) if entry.type == "slide" else np.asarray(entry.axis, float)
        closing = np.cross(-direction, bar)  # across the bar, square to the approach
        return facing(world, -direction, closing, other=self.approaches % 2 == 1)

    def _grasp(self, world: World, handle: np.ndarray, direction: np.ndarray) -> Chain:
        orientation = self._pull_orientation(world, direction)
        front = handle + direction * 0.10
        hover = max(float(world.hand[2]), float(handle[2]) + 0.08)
        return [
            move(world.clip(np.array([front[0], front[1], hover])), OPEN, 80, 0.015, orientation, TRANSIT_ANGLE),
            move(world.clip(front), OPEN, 60, 0.008, orientation),
            move(world.clip(handle), OPEN, 60, 0.004, orientation),
            move(world.clip(handle), CLOSED, careful_close_steps(world.action), None, orientation),
        ]

    def _contact(self, world: World, handle: np.ndarray, direction: np.ndarray) -> Chain:
        behind = PUSH_BEHIND_KNOB if is_knob(world, self.name) else PUSH_BEHIND
        start = handle - direction * behind
        start[2] = handle[2] + (0.01 if is_knob(world, self.name) else 0.0)
        orientation = self._push_orientation(world, direction)
        hover = max(float(world.hand[2]), float(handle[2]) + 0.08)
        # Rise as the hand is, and turn it only on the way to the start: turned over a cabinet,
        # the hand would sweep into it.
        return [
            move(world.clip(np.array([*world.hand[:2], hover])), CLOSED, 40, 0.02),
            move(world.clip(np.array([start[0], start[1], hover])), CLOSED, 80, 0.01, orientation, TRANSIT_ANGLE),
            move(world.clip(start), CLOSED, 60, 0.006, orientation),
        ]
