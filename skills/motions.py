"""Moving things without holding them, and turning held things: strike a ball so that it rolls, stand
a lying bar on its end (pushing along the table is `pushing.Push`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from faea.contract.rotations import axis_angle_matrix, rpy_to_matrix
from faea.skills import Chain, chain, move
from faea.skills.constants import CLOSED, OPEN, TRANSIT_ANGLE_FEW_STEPS
from faea.skills.failure import Failure
from faea.skills.handling import (
    LOOSE,
    Grab,
    Point,
    face_yaw,
    flat,
    rise_first,
    turned,
)
from faea.skills.lessons import Lessons
from faea.skills.phases import StandPhase, Step, StrikePhase, idle
from faea.skills.world import World, reach_along, unit, wrap, yaw_of


@dataclass
class Strike:
    """Hit a ball so that it rolls through a goal: the closed fingers, a flat face square to the line
    ball-to-goal, start just behind it at its centre's height and drive through it at full speed;
    then watch it roll (the chain stops the moment the goal is met)."""

    name: str
    goal: Point
    lessons: Lessons = field(default_factory=Lessons)
    follow: float = 0.15  # drive this far past the ball's centre
    failed: Failure | None = None
    phase: StrikePhase = StrikePhase.STRIKE
    start: np.ndarray | None = None
    watched: int = 0

    def next_move(self, world: World) -> Chain | None:
        steps: dict[StrikePhase, Step] = {StrikePhase.STRIKE: self._strike, StrikePhase.WATCH: self._watch}
        return steps[self.phase](world)

    def _strike(self, world: World) -> Chain:
        self.phase = StrikePhase.WATCH
        box = world.box(self.name)
        self.start = box.center.copy()
        direction = turned(flat(self.goal(world) - box.center), self.lessons.aim_deg)
        radius = reach_along(world, self.name, direction)
        z = max(world.support_height(), float(box.center[2]))
        behind = np.array([*(box.center[:2] - direction[:2] * (radius + 0.03)), z])
        through = np.array([*(box.center[:2] + direction[:2] * (self.follow + self.lessons.reach)), z])
        orientation = world.down(face_yaw(world, direction))
        hover = np.array([*behind[:2], box.top + 0.03])
        return chain(
            [
                *rise_first(world, float(hover[2]), CLOSED),
                move(world.clip(hover), CLOSED, 40, 0.015, orientation, angle_tolerance=TRANSIT_ANGLE_FEW_STEPS),
                move(world.clip(behind), CLOSED, 20, 0.006, orientation),
                move(world.clip(through), CLOSED, 12, 0.01, orientation),
            ]
        )

    def _watch(self, world: World) -> Chain | None:
        if self.watched < 6:
            self.watched += 1
            rest = world.clip(world.hand + np.array([0.0, 0.0, 0.03]))
            return chain([move(rest, CLOSED, 5, None), move(rest, CLOSED, 5, None)])
        return None

    def reflect(self, world: World, lessons: Lessons) -> None:
        """Turn the next strike by the angle the ball missed by; drive further if it stopped short."""
        if self.start is None:
            return
        goal = self.goal(world)
        wanted, got = goal - self.start, world.box(self.name).center - self.start
        if float(np.linalg.norm(got[:2])) < 0.05:
            lessons.reach += 0.05
            return
        miss = wrap(yaw_of(wanted) - yaw_of(got))
        lessons.aim_deg += float(np.clip(miss, -20.0, 20.0))
        if float(np.linalg.norm(got[:2])) < float(np.linalg.norm(wanted[:2])) * 0.8:
            lessons.reach += 0.05
        lessons.notes.append(f"strike: aim {lessons.aim_deg:+.1f}°, follow-through +{lessons.reach:.2f} m")


def tilted_down(world: World, yaw: float, axis: np.ndarray, degrees: float) -> list[float]:
    """Pointing down at `yaw`, then turned `degrees` about the world axis `axis`."""
    from faea.contract.rotations import rpy

    return rpy(axis_angle_matrix(unit(axis) * math.radians(degrees)) @ rpy_to_matrix([180.0, 0.0, yaw]))


@dataclass
class StandUp:
    """Stand a lying bar on its end: grip it loosely one finger-width inside one end, lift it clear,
    tilt the hand about the finger-closing axis so that the free end swings down, wait (watching its
    axis) until it hangs vertical, lower it onto the table and let go. The tilt is ManiSkill's own
    solution's (36°, gripping 0.10 of a 0.12 m half-length out); here the grip point is the end less
    the pads' half-width."""

    name: str
    lessons: Lessons = field(default_factory=Lessons)
    tilt: float = 36.0
    failed: Failure | None = None
    phase: StandPhase = StandPhase.GRAB
    grab: Grab | None = None
    along: float = 0.0
    half: float = 0.0
    waited: int = 0
    last_off: float = 180.0

    def off_vertical(self, world: World) -> float:
        """Degrees between the bar's long axis and the vertical."""
        size = np.asarray(world.objects()[self.name].size, dtype=float)
        axis = world.rotation(self.name)[:, int(np.argmax(size))]
        return math.degrees(math.acos(min(1.0, abs(float(axis[2])))))

    def next_move(self, world: World) -> Chain | None:
        box = world.box(self.name)  # every phase reads the bar (NotSeen until a state has shown it)
        if self.grab is None:
            _, self.half, _, _ = box.horizontal_extents()
            self.along = self.half - 0.02
            self.grab = Grab(self.name, along=self.along, grip=LOOSE, lessons=self.lessons)
        steps: dict[StandPhase, Step] = {
            StandPhase.GRAB: self._grab,
            StandPhase.TILT: self._tilt,
            StandPhase.SWING: self._swing,
            StandPhase.DONE: idle,
        }
        return steps[self.phase](world)

    def _grab(self, world: World) -> Chain | None:
        assert self.grab is not None
        move = self.grab.next_move(world)
        if move is not None or self.grab.failed:
            self.failed = self.grab.failed
            return move
        self.phase = StandPhase.TILT
        return self._tilt(world)

    def _tilt(self, world: World) -> Chain:
        box = world.box(self.name)
        self.phase = StandPhase.SWING
        # Hanging from the grip, the far end is `along + half` below it: rise until that clears.
        high = np.array([*world.hand[:2], self.along + self.half + 0.04 + world.support_height()])
        free = flat(box.center - world.hand)
        orientation = tilted_down(world, world.hand_yaw(), np.cross(free, [0.0, 0.0, -1.0]),
                                  self.tilt + self.lessons.tilt_deg)  # fmt: skip
        return chain([move(world.clip(high), LOOSE, 20, 0.015),
                      move(world.clip(high), LOOSE, 12, None, orientation, angle_tolerance=3.0)])  # fmt: skip

    def _swing(self, world: World) -> Chain:
        off = self.off_vertical(world)
        if off > 3.0 and self.waited < 10 and self.last_off - off > 0.5:
            self.last_off = off
            self.waited += 2
            return [move(world.clip(world.hand), LOOSE, 2, None)]
        self.phase = StandPhase.DONE
        hang = float(world.hand[2] - world.pos(self.name)[2])  # the grip above the bar's centre
        stand = np.array([*world.hand[:2], self.half + hang + 0.003 + self.lessons.release_dz])
        return chain([move(world.clip(stand), LOOSE, 20, 0.005), move(world.clip(stand), OPEN, 3, None),
                      move(world.clip(stand), OPEN, 4, None)])  # fmt: skip

    def reflect(self, world: World, lessons: Lessons) -> None:
        """It did not hang vertical: tilt more; it did, but did not stand: let go lower."""
        if self.last_off > 3.0:
            lessons.tilt_deg += 5.0
        else:
            lessons.release_dz -= 0.004
        lessons.notes.append(f"stand up: tilt +{lessons.tilt_deg:.0f}°, release {lessons.release_dz:+.3f} m")
