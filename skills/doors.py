"""Opening a latched door, and wiping markings off the table: skills that read the joints and markings
reset's geometry gives.

The door skill reads the state: the lever's handle point (``<latch>_pos``: a point near the lever's
tip), the lever's turn (``<latch>_qpos``, radians, positive down) and the door's opening
(``<hinge>_qpos``). The lever's axis is not in the state, so the skill measures it: it presses the
lever down a little and reads how far the handle point moved for the turn it made (a point on a
circle: the drop and the horizontal travel for a known angle give the radius and the lever's
direction). It then grips the lever loosely across its thickness, walks the hand round the arc until
the lever is turned down past what frees the latch, grips firmly and pulls the door open along the
way the handle moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from faea.contract.skills import FailureReason
from faea.skills import Chain, chain, move
from faea.skills.constants import CLOSED, OPEN
from faea.skills.failure import Failure
from faea.skills.handling import flat, rise_first, timed
from faea.skills.lessons import Lessons
from faea.skills.phases import DoorPhase, Step
from faea.skills.world import World, wrap

PRESS = 0.04  # the probe presses the lever's tip down this far
FINGER_BELOW = 0.011  # the closed fingers reach this far below the hand point
TURN_STEP = 15.0  # degrees of lever turn per waypoint round the arc
PULL = 0.04  # metres per pull


# How far to turn a latched door's lever before pulling: a lever turns down through a quarter turn to
# its stop, and its latch frees well before the stop (robosuite's at 75°). The state gives neither
# the range nor the latch, so the skill aims 5° short of the quarter turn: past any latch that frees
# by then, without pressing the lever into its stop.
UNLATCH_TURN = math.radians(90.0 - 5.0)


@dataclass
class OpenDoor:
    """Turn a latched door's lever down, then pull the door open (see the module docstring)."""

    hinge: str  # the door's joint
    latch: str  # the lever's joint: its handle point is the state's `<latch>_pos`
    lessons: Lessons = field(default_factory=Lessons)
    failed: Failure | None = None
    phase: DoorPhase = DoorPhase.PROBE
    start: np.ndarray | None = None
    shaft: np.ndarray | None = None
    lever: np.ndarray | None = None  # horizontal unit vector from the shaft to the tip
    normal: np.ndarray | None = None  # horizontal, from the door toward the robot
    radius: float = 0.0
    yaw: float = 0.0
    pulls: int = 0
    turns: int = 0
    last_handle: np.ndarray | None = None
    direction: np.ndarray | None = None

    def handle(self, world: World) -> np.ndarray:
        return world.pos(self.latch)

    def next_move(self, world: World) -> Chain | None:
        steps: dict[DoorPhase, Step] = {
            DoorPhase.PROBE: self._probe,
            DoorPhase.MEASURE: self._measure,
            DoorPhase.TURN: self._turn,
            DoorPhase.PULL: self._pull,
        }
        return steps[self.phase](world)

    def _probe(self, world: World) -> Chain:
        """Press the lever down at the handle point, the hand's wide side along the door (its fingers
        move across the hand: square to the door they would meet it)."""
        self.start = self.handle(world)
        guess = flat(
            self.start - world.pos(world.joints()[self.hinge].of)
        )  # roughly out of the door (the handle stands off it)
        self.yaw = world.closing_yaw(np.cross(guess, [0.0, 0.0, 1.0]))
        top = self.start + np.array([0.0, 0.0, 0.02 + FINGER_BELOW])  # fingers resting on the lever
        above = world.clip(top + np.array([0.0, 0.0, 0.06]))
        down = world.down(self.yaw)
        self.phase = DoorPhase.MEASURE
        return timed(world, [
            *rise_first(world, float(above[2]), CLOSED),  # up first: the lever stands out from the door
            move(above, CLOSED, 40, 0.01, down, angle_tolerance=5.0),
            move(world.clip(top), CLOSED, 20, 0.006, down),
            move(world.clip(top - np.array([0.0, 0.0, PRESS])), CLOSED, 15, 0.006, down),
            move(world.clip(top - np.array([0.0, 0.0, PRESS])), CLOSED, 4, None, down),
        ])  # fmt: skip

    def _measure(self, world: World) -> Chain | None:
        assert self.start is not None
        turn = float(world.state[f"{self.latch}_qpos"])
        moved = self.handle(world) - self.start
        if abs(turn) < math.radians(5.0) or moved[2] > -0.005:
            detail = f"the handle did not turn when pressed (turned {math.degrees(turn):.1f}°)"
            self.failed = Failure(FailureReason.JOINT_SHORT, detail, self.latch)
            return None
        self.radius = -float(moved[2]) / math.sin(abs(turn))
        self.lever = -flat(moved)  # the tip swings in toward the shaft as it goes down
        self.shaft = self.start - self.lever * self.radius
        normal = np.cross(self.lever, [0.0, 0.0, 1.0])
        self.normal = normal if float(np.dot(normal[:2], (world.base - self.shaft)[:2])) > 0 else -normal
        # The hand's wide side along the door, of the two such yaws the one it is nearer now.
        yaw = world.closing_yaw(self.lever)
        self.yaw = min((yaw, wrap(yaw + 180.0)), key=lambda y: abs(wrap(y - world.hand_yaw())))
        self.phase = DoorPhase.TURN
        return self._turn(world)

    def arc(self, angle: float, into: float = 0.0) -> np.ndarray:
        """The hand on the lever's turning circle at `angle`, on its pressed face (`into` it)."""
        assert self.shaft is not None and self.lever is not None
        up = np.array([0.0, 0.0, 1.0])
        along = math.cos(angle) * self.lever - math.sin(angle) * up
        face = math.sin(angle) * self.lever + math.cos(angle) * up
        return self.shaft + self.radius * along + face * (0.02 + FINGER_BELOW - into)

    def _turn(self, world: World) -> Chain | None:
        """Press the lever round its circle, a waypoint each `TURN_STEP`, pressing 1 cm into it."""
        now = float(world.state[f"{self.latch}_qpos"])
        goal = UNLATCH_TURN
        down = world.down(self.yaw)
        if now >= goal - math.radians(10.0) or self.turns >= 3:
            self.phase = DoorPhase.PULL
            self.last_handle = self.handle(world)
            return self._pull(world)
        self.turns += 1
        angles = np.arange(now + math.radians(TURN_STEP), goal + 1e-6, math.radians(TURN_STEP)).tolist()
        into = 0.01 + self.lessons.press
        return timed(world, [move(world.clip(self.arc(a, into)), CLOSED, 20, 0.008, down) for a in [*angles, goal]])

    def _pull(self, world: World) -> Chain | None:
        """Keep pressing the lever down and drag the door open with it: along the door's normal,
        re-aimed each pull along the way the handle went (round the hinge)."""
        assert self.normal is not None and self.last_handle is not None
        handle = self.handle(world)
        moved = handle - self.last_handle
        self.last_handle = handle
        if float(np.linalg.norm(moved[:2])) >= 0.01:
            self.direction = flat(moved)
        direction = self.direction if self.direction is not None else self.normal
        if self.pulls >= 12:
            detail = f"the door opened only to {float(world.state[f'{self.hinge}_qpos']):.2f} rad"
            self.failed = Failure(FailureReason.JOINT_SHORT, detail, self.hinge)
            return None
        self.pulls += 1
        target = world.hand + direction * PULL - self.lever_now(world) * (0.01 + self.lessons.press)  # on it
        return chain([move(world.clip(target), CLOSED, 15, 0.006, world.down(self.yaw), angle_tolerance=5.0),
                      move(world.clip(target), CLOSED, 1, None, world.down(self.yaw))])  # fmt: skip

    def lever_now(self, world: World) -> np.ndarray:
        """The lever's (horizontal) direction now: turned with the door as far as the door has opened."""
        assert self.lever is not None and self.normal is not None
        opened = float(world.state[f"{self.hinge}_qpos"])
        sense = 1.0 if float(np.cross(self.lever, self.normal)[2]) < 0 else -1.0
        c, s = math.cos(sense * opened), math.sin(sense * opened)
        return np.array([c * self.lever[0] - s * self.lever[1], s * self.lever[0] + c * self.lever[1], 0.0])

    def reflect(self, world: World, lessons: Lessons) -> None:
        """The lever slipped from under the fingers (or the door did not come): press harder on it."""
        lessons.press += 0.005
        turned = float(world.state.get(f"{self.latch}_qpos", 0))
        opened = float(world.state.get(f"{self.hinge}_qpos", 0))
        lessons.notes.append(
            f"door: lever {turned:.2f} rad, door {opened:.2f} rad; press {lessons.press * 1000:.0f} mm more"
        )


WIPE_SPACING = 0.015  # metres between the waypoints of a wiping pass (the markings lie 5 mm apart)
WIPE_CHUNK = 12  # waypoints per step call


@dataclass
class Wipe:
    """Wipe every marking off the table: the tool pressed onto the table (the workspace's floor is set
    below the table top for this), along the markings nearest first, in passes of `WIPE_CHUNK`
    waypoints; each pass re-plans over the markings the state says are left."""

    lessons: Lessons = field(default_factory=Lessons)
    failed: Failure | None = None
    passes: int = 0
    last_left: int = 10**6
    stuck: int = 0

    def next_move(self, world: World) -> Chain | None:
        assert world.geometry.markers is not None
        markers = np.asarray(world.geometry.markers.pos, dtype=float)
        left = [int(i) for i in world.state.get("markers_left", range(len(markers)))]
        if not left:
            return None
        self.stuck = self.stuck + 1 if len(left) >= self.last_left else 0
        self.last_left = len(left)
        if self.passes >= 40 or self.stuck >= 4:
            detail = f"{len(left)} markings were left after {self.passes} wiping passes"
            self.failed = Failure(FailureReason.OFF_TARGET, detail, "markers")
            return None
        self.passes += 1
        route = nearest_first(world.hand, markers[left])
        press = float(world.low[2])  # on (into) the table: the tool wipes only pressed onto it
        points = thin(route, WIPE_SPACING)[:WIPE_CHUNK]
        segments = []
        if float(world.hand[2]) > press + 0.03:  # not on the table yet: over the first marking, then down
            first = points[0]
            segments += [move(world.clip(np.array([first[0], first[1], press + 0.04])), OPEN, 40, 0.01),
                         move(world.clip(np.array([first[0], first[1], press])), OPEN, 20, 0.016)]  # fmt: skip
        segments += [move(world.clip(np.array([p[0], p[1], press])), OPEN, 12, 0.016) for p in points]
        return timed(world, segments)


def nearest_first(start: np.ndarray, points: np.ndarray) -> list[np.ndarray]:
    """The points in the order a greedy walk from `start` visits them (nearest next, in the plane)."""
    route, here, rest = [], np.asarray(start, dtype=float)[:2], [p for p in points]
    while rest:
        k = min(range(len(rest)), key=lambda i: float(np.linalg.norm(rest[i][:2] - here)))
        here = rest.pop(k)[:2]
        route.append(here)
    return route


def thin(route: list[np.ndarray], spacing: float) -> list[np.ndarray]:
    """The route with points closer than `spacing` to the last kept one dropped (the last always kept)."""
    kept = [route[0]]
    for point in route[1:]:
        if float(np.linalg.norm(point - kept[-1])) >= spacing:
            kept.append(point)
    if float(np.linalg.norm(route[-1] - kept[-1])) > 1e-9:
        kept.append(route[-1])
    return kept
