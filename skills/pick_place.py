"""Manipulation skills the scripted agent composes, each a small phase machine over tool results.

A skill answers `next_move(world)` with the next `step` call, or None once it is done; it sets
`failed` when it gives up. Every value comes from the tool results (`World`) or from a geometric
rule stated here: grasp across an object's narrow side when it fits between the fingers, else on
its rim; carry at a height clear of the tallest thing around; release just above the support.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from faea.contract.skills import FailureReason
from faea.skills import Chain, chain, move
from faea.skills.clearing import UNDER_RISE, way_out
from faea.skills.constants import (
    CLOSED,
    HELD_RISE_FULL_LIFT,
    OPEN,
    RELEASE_GAP_MESH_SUPPORT,
    TRANSIT_ANGLE,
    careful_close_steps,
)
from faea.skills.failure import Failure
from faea.skills.grasping import Ask, Grasp, closed_on_nothing, held, plan_grasp
from faea.skills.phases import PickPhase, PlacePhase, Step, idle
from faea.skills.targets import ELONGATED, REACH_SLACK, reach_miss
from faea.skills.world import World, wrap, yaw_of

CLEARANCE = 0.08  # transit this far above the tallest thing around
SHORT_DESCENT = 0.02  # a hand this far above the grasp point never got down to it
SPLIT_CLOSE = 0.005  # ... this far above, a close aimed at it may end unreached (the server's 1 cm)


@dataclass
class Pick:
    """Grasp an object and lift it clear: approach from above, close, lift; retry with a new plan."""

    name: str
    attempts: int = 3
    attempt: int = 0  # the grasp candidate to start from (a lesson from an earlier try can raise it)
    offset: np.ndarray | None = None  # a horizontal correction to every grasp point (a lesson)
    along: float = 0.0  # a grasp for what comes next (`grasping.plan_grasp`): along the long axis ...
    toward: Callable[[World], np.ndarray] | None = None  # ... toward this point ...
    final_yaw: float | None = None  # ... with the hand's yaw in range once turned to this
    failed: Failure | None = None
    phase: PickPhase = PickPhase.PLAN
    grasp: Grasp | None = None
    start_z: float = 0.0
    lift_z: float = 0.0
    tried: int = 0
    descended: bool = False  # the descent to this grasp was made again once

    def next_move(self, world: World) -> Chain | None:
        steps: dict[PickPhase, Step] = {
            PickPhase.PLAN: self._approach,
            PickPhase.APPROACH: self._close,
            PickPhase.CLOSED: self._lift_closed,
            PickPhase.LIFT: self._check,
            PickPhase.DONE: idle,
        }
        return steps[self.phase](world)

    def _close(self, world: World) -> Chain | None:
        """Over the grasp point: close there (and lift in the same call where the hand got down)."""
        assert self.grasp is not None
        # A rim grasp closes across the wall with the fingers 4 cm either side: it takes a larger miss.
        if float(np.linalg.norm(world.hand[:2] - self.grasp.point[:2])) > (0.025 if self.grasp.rim else 0.015):
            return self._retry(world, "the hand did not get over the grasp point")
        orientation = world.down(self.grasp.yaw)
        above = float(world.hand[2]) - float(self.grasp.point[2])
        if above > SHORT_DESCENT and not self.descended:
            # The call ended before the descent did (a turn still under way stalls a segment
            # early): go down once more before closing.
            self.descended = True
            return [move(world.clip(self.grasp.point), OPEN, 60, 0.005, orientation)]
        # Close toward the grasp point: where the hand stopped above it (on a bowl's rim, the palm
        # on a tall object), the fingers press on down as they close.
        grip = np.array([*self.grasp.point[:2], min(float(world.hand[2]), float(self.grasp.point[2]))])
        close = move(world.clip(grip), CLOSED, careful_close_steps(world.action), None, orientation)
        if above > SPLIT_CLOSE:
            # A close that ends short of its target stops the call there: the lift in its own call.
            self.phase = PickPhase.CLOSED
            return [close]
        self.phase = PickPhase.LIFT
        return chain(close, self._lift(world))

    def _lift_closed(self, world: World) -> Chain:
        self.phase = PickPhase.LIFT
        return self._lift(world)

    def _check(self, world: World) -> Chain | None:
        if self.held(world):
            self.phase = PickPhase.DONE
            return None
        return self._retry(world, "the object did not rise with the hand")

    def _lift(self, world: World) -> Chain:
        assert self.grasp is not None
        orientation = world.down(self.grasp.yaw)
        lift = np.array([*world.hand[:2], self.lift_z])
        out = way_out(world, self.name)
        if out is None:
            return [move(world.clip(lift), CLOSED, 60, 0.01, orientation)]
        # Under an open drawer: a little up, out from under it, then up (`clearing`).
        risen = world.hand + np.array([0.0, 0.0, UNDER_RISE])
        return chain([
            move(world.clip(risen), CLOSED, 30, 0.01, orientation),
            move(world.clip(risen + out), CLOSED, 40, 0.01, orientation),
            move(world.clip(lift + out), CLOSED, 60, 0.01, orientation),
        ])  # fmt: skip

    def _approach(self, world: World) -> Chain:
        toward = self.toward(world) if self.toward is not None else None
        grasp = self.grasp = plan_grasp(
            world, self.name, self.attempt, Ask(along=self.along, toward=toward, final_yaw=self.final_yaw)
        )
        self.descended = False
        if self.offset is not None:
            grasp.point[:2] += self.offset[:2]
        self.start_z = world.box(self.name).top
        self.lift_z = max(world.tallest_top() + CLEARANCE, float(grasp.point[2]) + 0.12)
        top = world.box(self.name).top
        above = np.array([*grasp.point[:2], max(top + 0.05, float(grasp.point[2]) + 0.08)])
        travel_z = max(float(world.hand[2]), float(above[2]))
        orientation = world.down(grasp.yaw)
        self.phase = PickPhase.APPROACH
        segments = [
            move(
                world.clip(np.array([*above[:2], travel_z])), OPEN, 80, 0.01, orientation, angle_tolerance=TRANSIT_ANGLE
            ),
            move(world.clip(above), OPEN, 60, 0.01, orientation),
            move(world.clip(grasp.point), OPEN, 60, 0.005, orientation),
        ]
        if travel_z > float(world.hand[2]) + 0.02:  # rise first, then cross over
            segments.insert(0, move(world.clip(np.array([*world.hand[:2], travel_z])), OPEN, 40, 0.02))
        return chain(segments)

    def _retry(self, world: World, why: str) -> Chain | None:
        self.attempt += 1
        self.tried += 1
        if self.tried >= self.attempts:
            closed = " (the fingers closed fully)" if closed_on_nothing(world) else ""
            detail = f"could not grasp {self.name}: {why}{closed} ({self.tried} attempts)"
            self.failed = Failure(FailureReason.GRASP_MISSED, detail, self.name)
            return None
        self.phase = PickPhase.PLAN
        clear = max(world.box(self.name).top + 0.06, float(world.hand[2]))  # just clear of it, for the next approach
        return [move(world.clip(np.array([*world.hand[:2], clear])), OPEN, 30, 0.01)]

    def held(self, world: World) -> bool:
        return held(world, self.name, self.start_z, HELD_RISE_FULL_LIFT)


Where = Callable[[World], tuple[np.ndarray, float]]
Room = tuple[np.ndarray, np.ndarray]  # an xy box: low corner, high corner


@dataclass
class Place:
    """Carry the held object so that its origin ends over a goal point, resting on a floor, then let go.

    `where(world)` gives, when the carry starts, the point the object's origin goes to (xy) and the
    height its bottom rests on (z): computed then, because a goal region moves with its drawer.
    """

    name: str
    where: Where
    align: Callable[[World], np.ndarray | None] | None = None  # a direction the object's long side goes along
    shift: np.ndarray | None = None  # a horizontal correction to the goal point (a lesson from an earlier try)
    snug: bool = False  # the goal barely holds the object: measure it over the goal before going down
    room: Callable[[World], Room] | None = None  # the xy box the origin may end in (a region's inside)
    failed: Failure | None = None
    phase: PlacePhase = PlacePhase.CARRY
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _goal: np.ndarray = field(default_factory=lambda: np.zeros(3))  # where the origin goes (set by the carry)
    _release_z: float = 0.0

    def _alignment(self, world: World) -> float | None:
        """The hand turn (degrees, within ±90) that lays the object's long side along `align`."""
        direction = self.align(world) if self.align is not None else None
        if direction is None:
            return None
        long_dir, long_half, _, short_half = world.box(self.name).horizontal_extents()
        if long_half < ELONGATED * short_half:
            return None
        return wrap(yaw_of(direction) - yaw_of(long_dir) + 90.0) % 180.0 - 90.0

    def next_move(self, world: World) -> Chain | None:
        steps: dict[PlacePhase, Step] = {
            PlacePhase.CARRY: self._carry,
            PlacePhase.CORRECT: self._correct,
            PlacePhase.RELEASE: self._release,
            PlacePhase.DONE: idle,
        }
        return steps[self.phase](world)

    def _carry(self, world: World) -> Chain | None:
        goal, floor = self.where(world)
        if self.shift is not None:
            goal = goal.copy()
            goal[:2] += self.shift[:2]
        self.offset = world.pos(self.name) - world.hand  # the object relative to the hand, as held
        bottom_below_hand = float(world.hand[2] - world.box(self.name).bottom)
        release_z = floor + RELEASE_GAP_MESH_SUPPORT + bottom_below_hand
        carry_z = max(float(world.hand[2]), world.tallest_top() + CLEARANCE + bottom_below_hand * 0.5, release_z + 0.05)
        # Where the object is let go must be reached; above it the server pulls the carry in.
        room = self.room(world) if self.room is not None else None
        turn, offset, goal = carry_turn(world, goal, self.offset, self._alignment(world), release_z, room)
        hand_goal = goal[:2] - offset[:2]
        orientation = world.down(wrap(world.hand_yaw() + turn)) if turn else None
        lift = world.clip(np.array([*world.hand[:2], carry_z]))
        over = move(world.clip(np.array([*hand_goal, carry_z])), CLOSED, 100, 0.008, orientation)
        down = move(world.clip(np.array([*hand_goal, release_z])), CLOSED, 60, 0.006, orientation)
        if self.snug or (turn and self._alignment(world) is not None):
            # Into a slot, or a region the object barely fits (an elongated object along an
            # elongated region; a book in a caddy's compartment): the object turns and swings
            # in the hand, so it is measured over the goal and the hand corrected before it goes
            # down (`correct`): its body centred, not its origin (a book's origin is off its
            # middle; the origin stays well inside the region).
            self.phase, self._goal, self._release_z = PlacePhase.CORRECT, goal, release_z
            return [move(lift, CLOSED, 40, 0.02), over]
        self.phase = PlacePhase.RELEASE
        return [move(lift, CLOSED, 40, 0.02), over, down]

    def _correct(self, world: World) -> Chain | None:
        self.phase = PlacePhase.RELEASE
        hand_goal = world.hand[:2] + (self._goal[:2] - world.box(self.name).center[:2])
        above = world.clip(np.array([*hand_goal, world.hand[2]]))
        down = move(world.clip(np.array([*hand_goal, self._release_z])), CLOSED, 80, 0.006)
        return [move(above, CLOSED, 40, 0.004), down]

    def _release(self, world: World) -> Chain | None:
        self.phase = PlacePhase.DONE
        up = world.clip(world.hand + np.array([0, 0, 0.1]))
        return [move(world.clip(world.hand), OPEN, careful_close_steps(world.action)), move(up, OPEN, 40, 0.01)]


def into_room(
    world: World, goal: np.ndarray, turned: np.ndarray, z: float | None, room: Room | None
) -> tuple[np.ndarray, float]:
    """`goal`, moved within `room` (the xy box the held object's origin may end in) by as much as the
    arm's reach pulls the hand in (a stove's cook region past the reach at the workspace's edge is
    filled on its near side), and how far the reach still pulls the hand in after that."""
    miss = reach_miss(world, goal[:2] - turned[:2], z)
    if room is not None and float(np.linalg.norm(miss)) >= REACH_SLACK:
        goal = goal.copy()
        goal[:2] = np.clip(goal[:2] + miss, room[0], room[1])
        miss = reach_miss(world, goal[:2] - turned[:2], z)
    return goal, float(np.linalg.norm(miss))


def _turned(offset: np.ndarray, turn: float) -> np.ndarray:
    c, s = math.cos(math.radians(turn)), math.sin(math.radians(turn))
    return np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1], offset[2]])


def carry_turn(
    world: World,
    goal: np.ndarray,
    offset: np.ndarray,
    aligned: float | None = None,
    release_z: float | None = None,
    room: Room | None = None,
) -> tuple[float, np.ndarray, np.ndarray]:
    """The hand yaw turn (degrees) for the carry, the object's offset from the hand after it, and the
    goal (moved within `room` where the reach cuts it: `into_room`).

    With `aligned` (a turn that lines the object up with its goal), that turn or the one a half
    turn from it. Otherwise the smallest turn that brings the hand over a reachable point (in the
    workspace box, and not pulled in by the reach at height `release_z`) when the held object's origin is
    at `goal`: an object held far from its origin (a pan or a moka pot by its handle) can put the
    hand out of reach when the object goes near the edge, and turning the hand swings the object
    around it. Without orientation control, no turn.
    """
    if not world.rotates:
        return 0.0, offset, into_room(world, goal, offset, release_z, room)[0]
    if aligned is not None:
        turns: tuple[float, ...] = (aligned, wrap(aligned + 180.0))
    elif float(np.linalg.norm(offset[:2])) < 0.05:
        return 0.0, offset, into_room(world, goal, offset, release_z, room)[0]
    else:
        turns = (0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0, 120.0, -120.0)
    fits = []
    for turn in turns:
        turned = _turned(offset, turn)
        moved, miss = into_room(world, goal, turned, release_z, room)
        hand = moved[:2] - turned[:2]
        inside = np.all(hand >= world.low[:2] + 0.01) and np.all(hand <= world.high[:2] - 0.01)
        if inside and miss < REACH_SLACK:
            return turn, turned, moved
        fits.append((miss, turn, turned, moved))
    if aligned is not None:
        turned = _turned(offset, aligned)
        return aligned, turned, into_room(world, goal, turned, release_z, room)[0]
    if room is not None:  # none fits: the turn the reach pulls in least
        _, turn, turned, moved = min(fits, key=lambda fit: fit[0])
        return turn, turned, moved
    return 0.0, offset, goal
