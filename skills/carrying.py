"""Carrying a held object to where it goes: over it (high enough to clear what is around, or at a
given height where walls or posts are not in the geometry), re-aimed from where the object hangs
once there, lowered (in one move, or in guided pieces onto a post), let go, backed off.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from faea.contract.rotations import rpy_to_matrix
from faea.skills import Chain, chain, move
from faea.skills.constants import CLOSED, OPEN, TRANSIT_ANGLE_FEW_STEPS, close_steps
from faea.skills.failure import Failure
from faea.skills.handling import (
    Orientation,
    Point,
    clearance_top,
    fixed_down,
    rise_first,
    timed,
)
from faea.skills.phases import CarryPhase, Step, idle
from faea.skills.world import World, wrap

YawFit = Callable[[World], list[float] | None]  # the turns (deg) that square a held object now; None: any


@dataclass
class Carry:
    """Carry the held object so that its origin ends at `where(world)`, optionally coming down onto it
    from `approach` metres above, letting go and backing off `retreat` metres up.

    The object's offset from the hand is measured when the carry starts (as the fingers hold it).
    """

    name: str
    where: Point
    approach: float = 0.0
    tolerance: float = 0.005
    release: bool = False
    retreat: float = 0.05
    grip: float = CLOSED
    hold: int = 0
    orientation: Orientation | None = None
    transit: float | None = None  # cross at this hand height (over walls the geometry does not list)
    far_side: bool = False  # turn the hand so that an object held off-centre hangs beyond it (reach)
    guided: bool = False  # lower in pieces, re-aimed from where the object hangs (onto a post)
    fits: YawFit | None = None  # with far_side: the turns that square the held object with what it goes onto
    failed: Failure | None = None
    phase: CarryPhase = CarryPhase.CARRY
    pieces: int = 0
    blocked: int = 0
    last_z: float = math.inf

    def next_move(self, world: World) -> Chain | None:
        steps: dict[CarryPhase, Step] = {
            CarryPhase.CARRY: self._travel,
            CarryPhase.LOWER: self._travel,
            CarryPhase.RELEASE: self._release,
            CarryPhase.DONE: idle,
        }
        return steps[self.phase](world)

    def _release(self, world: World) -> Chain:
        """Where the hand got to: a lowering the arm cannot finish still lets go."""
        self.phase = CarryPhase.DONE
        here = world.clip(world.hand)
        up = world.clip(world.hand + np.array([0.0, 0.0, self.retreat]))
        return chain([move(here, OPEN, close_steps(world.action) - 1, None), move(up, OPEN, 30, 0.015)])

    def _travel(self, world: World) -> Chain | None:
        """To the goal (over it first, where there is an approach), then down onto it."""
        # The object's offset from the hand as it hangs now (it may have swung in the fingers).
        offset = world.pos(self.name) - world.hand
        orientation = self.orientation(world) if self.orientation is not None else None
        if (
            orientation is not None
            and self.phase is CarryPhase.LOWER
            and abs(wrap(orientation[2] - world.hand_yaw())) > 8.0
        ):
            # The wrist did not get there (its range is narrower here than described): stop forcing it.
            self.orientation = fixed_down(world.hand_yaw())
            orientation = self.orientation(world)
        if self.far_side and self.phase is CarryPhase.CARRY:
            height = max(self.transit or -math.inf, float(self.where(world)[2] - offset[2]) + self.approach)
            fits = self.fits(world) if self.fits is not None else None
            turn = far_side_turn(world, offset, self.where(world), height, fits)
            offset = rpy_to_matrix([0.0, 0.0, turn]) @ offset
            self.orientation = fixed_down(wrap(world.hand_yaw() + turn))
            orientation = self.orientation(world)
        goal = world.reachable(self.where(world) - offset)
        segments: Chain = []
        if self.phase is CarryPhase.CARRY and self.approach > 0:  # over the goal first; re-aimed from there
            self.phase = CarryPhase.LOWER
            over = goal + np.array([0.0, 0.0, self.approach])
            if self.transit is not None:  # unseen things below (a post, walls): re-aim up there
                over[2] = max(float(over[2]), self.transit)
            below = float(world.hand[2]) - world.box(self.name).bottom  # the held object hangs this far down
            others = clearance_top(world, self.name, world.hand, over)  # what the path must pass above
            transit = max(float(over[2]), others + 0.015 + below, self.transit or -math.inf)
            segments += rise_first(world, transit, self.grip)
            if transit > float(over[2]) + 0.005:
                cross = np.array([*over[:2], transit])
                segments.append(
                    move(world.clip(cross), self.grip, 40, 0.012, orientation, angle_tolerance=TRANSIT_ANGLE_FEW_STEPS)
                )
            # Square over the goal before coming down: a corner swinging in would nudge what is there.
            segments.append(move(world.clip(over), self.grip, 40, 0.005, orientation, angle_tolerance=3.0))
            return timed(world, segments)
        if self.guided:
            return guided_piece(self, world, goal, orientation)
        self.phase = CarryPhase.RELEASE if self.release else CarryPhase.DONE
        segments.append(move(world.clip(goal), self.grip, 40, self.tolerance, orientation, angle_tolerance=5.0))
        if self.hold:
            segments += [move(world.clip(goal), self.grip, self.hold, None) for _ in range(2)]
        return timed(world, segments)


GUIDE_PIECE = 0.03  # a guided lowering goes down this far per call ...
GUIDE_TRIES = 5  # ... and, blocked, lifts, re-aims and tries again this often


def guided_piece(carry: Carry, world: World, goal: np.ndarray, orientation: list[float] | None) -> Chain | None:
    """One piece of a guided lowering (see `Carry.guided`)."""
    z = float(world.pos(carry.name)[2])
    target_z = float(carry.where(world)[2])
    stuck = carry.last_z - z < 0.004
    carry.last_z = z
    if z <= target_z + 0.01 or carry.blocked >= GUIDE_TRIES or carry.pieces > 20:
        carry.phase = CarryPhase.RELEASE if carry.release else CarryPhase.DONE
        return carry.next_move(world)
    carry.pieces += 1
    if stuck and carry.pieces > 1:  # resting on something: up a little, re-aimed, and down again
        carry.blocked += 1
        up = np.array([goal[0], goal[1], float(world.hand[2]) + 0.015])
        return chain([move(world.clip(up), carry.grip, 15, 0.005, orientation)])
    down = np.array([goal[0], goal[1], max(float(goal[2]), float(world.hand[2]) - GUIDE_PIECE)])
    return [move(world.clip(down), carry.grip, 25, 0.004, orientation)]


def far_side_turn(
    world: World, offset: np.ndarray, goal: np.ndarray, height: float, fits: list[float] | None = None
) -> float:
    """Degrees to turn the hand about the vertical so that an object held off-centre can be brought
    over `goal` at hand height `height`: the smallest turn whose hand target is inside the reach,
    else the one that gets nearest. Within 150° of the reset yaw (the action description's range).
    `fits`: only these turns, when any is in range."""
    now = wrap(world.hand_yaw() - world.reset_yaw)
    in_range = [float(t) for t in range(-180, 181, 10) if abs(now + t) <= 150]
    fitting = [t for t in fits or [] if abs(now + t) <= 150]
    if not fitting and float(np.linalg.norm(offset[:2])) < 0.02:
        return 0.0

    def miss(turn: float) -> float:
        hand = goal - rpy_to_matrix([0.0, 0.0, turn]) @ offset
        hand[2] = height
        return float(np.linalg.norm(world.reachable(hand)[:2] - hand[:2]))

    turns = sorted(fitting or in_range, key=abs)
    inside = [t for t in turns if miss(t) < 0.003]
    return inside[0] if inside else min(turns, key=miss)
