"""Direct skills for tight step budgets (ManiSkill's 50-step tries): few, straight segments per call.

Each skill is a small phase machine over tool results, like `pick_place`'s: `next_move(world)`
gives the next `step` call or None once done, and `failed` says why it gave up. The skills here
chain a whole motion into one call (approach, grasp and lift; carry, lower, release and back off),
come down diagonally instead of stopping above things, and read the `Lessons` (`faea.skills.lessons`)
earlier tries filled in (`reflect`). Every value comes from the tool results or a rule stated here.
This module holds the shared rules (reach, clearance, timing), taking hold (`Grab`, with the one grasp
planner, `grasping.plan_grasp`) and holding still (`Hold`); `carrying` and `motions` hold the rest.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from faea.contract.rotations import axis_angle_matrix
from faea.contract.segment import MAX_STEPS_PER_CALL
from faea.contract.skills import FailureReason
from faea.skills import Chain, move
from faea.skills.constants import CLOSED, HELD_RISE_SHORT_LIFT, OPEN, SHORT_LIFT, TRANSIT_ANGLE_FEW_STEPS, close_steps
from faea.skills.failure import Failure
from faea.skills.grasping import Ask, held, plan_grasp
from faea.skills.lessons import Lessons
from faea.skills.phases import GrabPhase, Step, idle
from faea.skills.world import World, unit, wrap, yaw_of

ABOVE = 0.025  # the hand comes down onto a grasp from this far above the object's top
ABOVE_TOLERANCE = 0.006  # ... square over it within this (coming down slantwise lands a finger on it)
PUSH_CLEAR = 0.025  # a push starts with the fingers this far behind the object's back face
LOOSE = 0.6  # a loose grip: a held bar turns in the fingers as it swings (standing a peg up)


SLOWEST = 0.01  # metres per control step: the slowest a hand travels (robosuite's OSC, carrying)


def timed(world: World, segments: Chain) -> Chain:
    """The segments, each that must reach its target given steps for its length at `SLOWEST`."""
    out, start = [], world.hand
    for segment in segments:
        target = np.asarray(segment.target, dtype=float)
        if segment.tolerance is not None:
            need = 20 + int(float(np.linalg.norm(target - start)) / SLOWEST)
            segment = segment.model_copy(update={"max_steps": min(MAX_STEPS_PER_CALL, max(segment.max_steps, need))})
        out.append(segment)
        start = target
    return out


def flat(vector: np.ndarray) -> np.ndarray:
    return unit(np.array([vector[0], vector[1], 0.0]))


def turned(direction: np.ndarray, degrees: float) -> np.ndarray:
    return axis_angle_matrix(np.array([0.0, 0.0, math.radians(degrees)])) @ direction


def face_yaw(world: World, direction: np.ndarray) -> float:
    """A yaw that puts a face of the closed fingers square to `direction` (every 90°: the nearest to
    the hand's yaw now, so the hand turns little)."""
    base = yaw_of(direction)
    return min((wrap(base + k * 90.0) for k in range(4)), key=lambda y: abs(wrap(y - world.hand_yaw())))


def paced(
    world: World,
    start: np.ndarray,
    end: np.ndarray,
    pace: float,
    gripper: float,
    orientation: list[float] | None = None,
) -> Chain:
    """A straight line as waypoints `pace` metres apart, each ended when the hand is within most of a
    pace of it: the hand moves about `pace` per control step instead of at the controller's full
    speed (a pushed object then stops where the hand does instead of sliding on)."""
    pieces = max(1, math.ceil(float(np.linalg.norm(end - start)) / pace))
    points = [start + (end - start) * (i + 1) / pieces for i in range(pieces)]
    moves = [move(world.clip(p), gripper, 6, 0.7 * pace, orientation, angle_tolerance=5.0) for p in points[:-1]]
    return [*moves, move(world.clip(points[-1]), gripper, 20, 0.005, orientation, angle_tolerance=5.0)]


def clearance_top(world: World, name: str, start: np.ndarray, end: np.ndarray, margin: float = 0.02) -> float:
    """The highest top of the other objects and fixtures (a wall) that the straight path start-end (xy)
    of the object `name` passes over, its footprint grown by its own reach: its bottom must pass above."""
    radius = max(float(v) for v in world.box(name).half[:2]) + margin
    path = [start[:2] + (end[:2] - start[:2]) * t for t in np.linspace(0.0, 1.0, 21)]
    top = -math.inf
    for other in world.objects():
        if other == name or not world.has(other):
            continue
        box = world.box(other)
        for point in path:
            local = box.axes.T @ (np.array([point[0], point[1], box.center[2]]) - box.center)
            if np.all(np.abs(local[:2]) <= box.half[:2] + radius):
                top = max(top, box.top)
                break
    return top


def rise_first(world: World, height: float, gripper: float) -> Chain:
    """A straight rise to `height` before crossing over, when the hand is well below it."""
    if float(world.hand[2]) < height - 0.02:
        return [move(world.clip(np.array([*world.hand[:2], height])), gripper, 30, 0.02)]
    return []


@dataclass
class Grab:
    """Take hold of an object: come down onto the grasp, close, rise `SHORT_LIFT`; retry lower if it slips."""

    name: str
    along: float = 0.0
    grip: float = CLOSED
    lessons: Lessons = field(default_factory=Lessons)
    toward: Callable[[World], np.ndarray] | None = None
    final_yaw: float | None = None
    attempts: int = 2
    failed: Failure | None = None
    phase: GrabPhase = GrabPhase.PLAN
    tried: int = 0
    start_z: float = 0.0
    missed: bool = False

    def next_move(self, world: World) -> Chain | None:
        steps: dict[GrabPhase, Step] = {GrabPhase.PLAN: self._grasp, GrabPhase.CHECK: self._check, GrabPhase.DONE: idle}
        return steps[self.phase](world)

    def _check(self, world: World) -> Chain | None:
        """Risen: held, or grasp again (lower), or give up."""
        if self.held(world):
            self.phase = GrabPhase.DONE
            return None
        self.tried += 1
        self.missed = not over(world, self.name, world.hand)
        if self.tried >= self.attempts:
            detail = f"could not grasp {self.name}: it did not rise with the hand ({self.tried} grasps)"
            self.failed = Failure(FailureReason.GRASP_MISSED, detail, self.name)
            return None
        self.phase = GrabPhase.PLAN
        return self._grasp(world)

    def _grasp(self, world: World) -> Chain:
        """Down onto the grasp, close and rise `SHORT_LIFT`, in one call."""
        dz = self.lessons.grasp_dz - 0.005 * self.tried
        toward = self.toward(world) if self.toward is not None else None
        along = self.along + self.lessons.grasp_along
        ask = Ask(along=along, dz=dz, toward=toward, final_yaw=self.final_yaw, least_turn=True)
        grasp = plan_grasp(world, self.name, ask=ask)
        self.start_z = world.box(self.name).top  # the top: a bar held by one end rises only there
        down = world.down(grasp.yaw)
        above = np.array([*grasp.point[:2], max(world.box(self.name).top, float(grasp.point[2])) + ABOVE])
        lift = grasp.point + np.array([0.0, 0.0, SHORT_LIFT])
        self.phase = GrabPhase.CHECK
        careful = self.lessons.slow
        return timed(world, [
            *rise_first(world, float(above[2]), OPEN),
            move(world.clip(above), OPEN, 40, ABOVE_TOLERANCE * careful, down, TRANSIT_ANGLE_FEW_STEPS),
            move(world.clip(grasp.point), OPEN, 30, 0.005 * careful, down, angle_tolerance=4.0),
            move(world.clip(grasp.point), self.grip, close_steps(world.action), None, down),
            move(world.clip(lift), self.grip, 20, 0.012, down),
        ])  # fmt: skip

    def reflect(self, world: World, lessons: Lessons) -> None:
        """Closed beside the object: back to the rule's grasp point; closed over it: grasp lower."""
        if self.missed:
            lessons.grasp_along, lessons.grasp_dz = 0.0, 0.0
            lessons.notes.append(f"grab: the fingers closed beside {self.name}; back to the grasp rule")
        else:
            lessons.grasp_dz -= 0.006
            lessons.notes.append(f"grab: {self.name} slipped; grasp {-lessons.grasp_dz * 1000:.0f} mm lower")

    def held(self, world: World) -> bool:
        return held(world, self.name, self.start_z, HELD_RISE_SHORT_LIFT)


def over(world: World, name: str, point: np.ndarray, margin: float = 0.005) -> bool:
    """Whether `point` lies over the object's footprint (within `margin`)."""
    box = world.box(name)
    local = box.axes.T @ (np.array([point[0], point[1], box.center[2]]) - box.center)
    return bool(np.all(np.abs(local[:2]) <= box.half[:2] + margin))


Point = Callable[[World], np.ndarray]


def fixed_down(yaw: float) -> Callable[[World], list[float] | None]:
    """An orientation rule: pointing down at this yaw."""
    return lambda world: world.down(yaw)


Orientation = Callable[[World], "list[float] | None"]


@dataclass
class Hold:
    """Hold still with the gripper as it is, until the benchmark's check (an arm at rest) holds."""

    gripper: float = OPEN
    times: int = 3
    failed: Failure | None = None
    held: int = 0

    def next_move(self, world: World) -> Chain | None:
        if self.held >= self.times:
            return None
        self.held += 1
        here = world.clip(world.hand)
        return [move(here, self.gripper, 3), move(here, self.gripper, 3)]
