"""What the scripted agent knows of the world: only what `reset` and `step` returned.

`World` wraps the reset result (`faea.contract.ResetResult`: action space, geometry, goal) and the
latest state, and answers
geometric questions with documented rules: an object's box in the world (from its size, box
centre and pose), its top and footprint, the hand yaw that closes the fingers across a given
direction, a hand orientation pointing straight down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from faea.contract.action import ActionSpace
from faea.contract.goals import Predicate
from faea.contract.results import Geometry, Goal, JointGeometry, ObjectGeometry, RegionGeometry, ResetResult
from faea.contract.rotations import Pose, rpy_to_matrix


class NotSeen(KeyError):
    """A state field the plan needs that no state has shown yet (a missed detection): look again."""


class Observed(dict):
    """A state as the agent holds it: a missing field is `NotSeen`, not any `KeyError`."""

    def __missing__(self, key: str) -> Any:
        raise NotSeen(key)


LOOKS = 20  # get_obs calls to find an object that no state has shown yet


def remembered(previous: dict[str, Any], state: dict[str, Any]) -> Observed:
    """`state`, with each pose field it lacks (a missed detection) taken from `previous`."""
    kept = {k: v for k, v in previous.items() if k.endswith(("_pos", "_rpy")) and k not in state}
    return Observed({**state, **kept})


@dataclass(frozen=True)
class Box:
    """An object's collision box in the world: centre, axes (columns) and half-extents."""

    center: np.ndarray
    axes: np.ndarray
    half: np.ndarray

    def reach(self, direction: np.ndarray) -> float:
        """How far the box reaches from its centre along `direction` (a unit vector)."""
        return float(np.sum(np.abs(self.axes.T @ np.asarray(direction, dtype=float)) * self.half))

    def corners(self) -> np.ndarray:
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return self.center + (signs * self.half) @ self.axes.T

    @property
    def top(self) -> float:
        return float(self.corners()[:, 2].max())

    @property
    def bottom(self) -> float:
        return float(self.corners()[:, 2].min())

    def horizontal_extents(self) -> tuple[np.ndarray, float, np.ndarray, float]:
        """The footprint's (long direction, half-length, short direction, half-width), horizontal units."""
        best: list[tuple[float, np.ndarray]] = []
        for axis in range(3):
            direction = self.axes[:, axis].copy()
            direction[2] = 0.0
            norm = float(np.linalg.norm(direction))
            if norm > 0.5:  # this body axis lies (mostly) horizontal
                best.append((float(self.half[axis]) * norm, direction / norm))
        if len(best) < 2:  # a tilted object: fall back on the world box
            corners = self.corners()
            extent = (corners.max(axis=0) - corners.min(axis=0)) / 2
            x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
            return (x, extent[0], y, extent[1]) if extent[0] >= extent[1] else (y, extent[1], x, extent[0])
        best.sort(key=lambda item: -item[0])
        (long_half, long_dir), (short_half, short_dir) = best[0], best[-1]
        return long_dir, long_half, short_dir, short_half


def yaw_of(direction: np.ndarray) -> float:
    return math.degrees(math.atan2(float(direction[1]), float(direction[0])))


def wrap(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0


def unit(vector: np.ndarray) -> np.ndarray:
    """`vector` scaled to length 1 (the x axis for a vector too short to have a direction)."""
    norm = float(np.linalg.norm(vector))
    return vector / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])


class World:
    """The reset result (`ResetResult`: action space, geometry, goal) plus the latest state."""

    def __init__(self, opening: ResetResult) -> None:
        self.opening = opening
        self.action: ActionSpace = opening.action
        self.geometry: Geometry = opening.geometry or Geometry()
        self.goal: Goal = opening.goal or Goal()
        self.instruction = opening.instruction
        self.state: dict[str, Any] = dict(opening.state)
        self.low = np.asarray(self.action.position_low, dtype=float)
        self.high = np.asarray(self.action.position_high, dtype=float)
        self.reset_yaw = float(opening.state.get("hand_rpy", [180, 0, 0])[2])
        self.base = self._robot_base()
        self.rotates = self.action.orientation_control
        # Which hand axis the fingers close along (the action space's closing_axis; default x, the
        # Panda's OSC site): a y axis turns every grasp yaw by 90°.
        axis = np.asarray(self.action.closing_axis or (1.0, 0.0, 0.0), dtype=float)
        self.closing_offset = 90.0 if abs(axis[1]) > abs(axis[0]) else 0.0

    def _robot_base(self) -> np.ndarray:
        """The robot base, as the action space gives it (base_position), else the workspace's near
        side (the arm reaches from there)."""
        if self.action.base_position is not None:
            return np.asarray(self.action.base_position, dtype=float)
        return np.array([self.low[0] - 0.3, (self.low[1] + self.high[1]) / 2, self.low[2]])

    @property
    def predicates(self) -> list[Predicate]:
        """The goal's predicates (none where the goal is unstated)."""
        return list(self.goal.predicates or [])

    def at_reset(self) -> World:
        """The world as reset left it."""
        return World(self.opening)

    def update(self, state: dict[str, Any]) -> None:
        self.state = state

    # --- objects ---------------------------------------------------------------------------------

    def objects(self) -> dict[str, ObjectGeometry]:
        """Each object's geometry (none in vision mode, where the geometry lists only names)."""
        objects = self.geometry.objects
        return objects if isinstance(objects, dict) else {}

    def joints(self) -> dict[str, JointGeometry]:
        return self.geometry.joints or {}

    def regions(self) -> dict[str, RegionGeometry]:
        return self.geometry.regions or {}

    def graspable(self, name: str) -> bool:
        """Whether the geometry lets the gripper take the object (not marked `graspable: false`)."""
        entry = self.objects().get(name)
        return entry is None or entry.graspable is not False

    def has(self, name: str) -> bool:
        entry = self.objects().get(name)
        return f"{name}_pos" in self.state or (entry is not None and entry.pos is not None)

    def pos(self, name: str) -> np.ndarray:
        """Where an object, a fixture or a region is: the state's `<name>_pos`, else its fixed pose."""
        if f"{name}_pos" in self.state:
            return np.asarray(self.state[f"{name}_pos"], dtype=float)
        entry = self.objects().get(name) or self.regions().get(name)
        if entry is None or entry.pos is None:
            raise NotSeen(f"{name}_pos")
        return np.asarray(entry.pos, dtype=float)

    def rotation(self, name: str) -> np.ndarray:
        entry = self.objects().get(name)
        fixed = entry.rpy if entry is not None and entry.rpy is not None else (0, 0, 0)
        return rpy_to_matrix(self.state.get(f"{name}_rpy", fixed))

    def box(self, name: str) -> Box:
        entry = self.objects().get(name) or ObjectGeometry(size=(0.02, 0.02, 0.02))
        placed = Pose(self.pos(name), self.rotation(name))  # the object's frame; its box centre is in it
        return Box(placed.point(entry.center), placed.rotation, np.asarray(entry.size, dtype=float))

    # --- the hand --------------------------------------------------------------------------------

    @property
    def hand(self) -> np.ndarray:
        return np.asarray(self.state["hand_pos"], dtype=float)

    def hand_yaw(self) -> float:
        return float(self.state.get("hand_rpy", [180, 0, self.reset_yaw])[2])

    def gripper_gap(self) -> float:
        return float(self.state.get("gripper_opening", 0.0))

    def closing_yaw(self, direction: np.ndarray) -> float:
        """The hand yaw (pointing down) that closes the fingers along `direction`, nearest the reset yaw.

        The gripper is symmetric, so a direction and its opposite give the same grasp: of the two
        yaws, the one nearer the reset yaw keeps the wrist inside its joint range.
        """
        yaw = yaw_of(direction) - self.closing_offset
        return min((wrap(yaw + k * 180.0) for k in (-1, 0, 1)), key=lambda y: abs(wrap(y - self.reset_yaw)))

    def closing_direction(self, yaw: float) -> np.ndarray:
        """The horizontal direction the fingers close along when the hand points down at `yaw`."""
        angle = math.radians(yaw + self.closing_offset)
        return np.array([math.cos(angle), math.sin(angle), 0.0])

    def down(self, yaw: float | None = None) -> list[float] | None:
        """A hand orientation pointing straight down at `yaw` (None where orientation is not controllable)."""
        if not self.rotates:
            return None
        return [180.0, 0.0, round(self.reset_yaw if yaw is None else yaw, 2)]

    def clip(self, point: np.ndarray) -> list[float]:
        return [float(v) for v in np.clip(point, self.low, self.high)]

    def reachable(self, point: np.ndarray) -> np.ndarray:
        """Where a target ends up (the action description's rule): in the workspace box, then pulled
        toward `reach_center` until inside the reach ellipsoid, alternating a few times."""
        clipped = np.clip(np.asarray(point, dtype=float), self.low, self.high)
        if self.action.reach_center is None or self.action.reach_radii is None:
            return clipped
        center, radii = (
            np.asarray(self.action.reach_center, dtype=float),
            np.asarray(self.action.reach_radii, dtype=float),
        )
        for _ in range(4):
            scale = float(np.linalg.norm((clipped - center) / radii))
            if scale <= 1.0:
                break
            clipped = np.clip(center + (clipped - center) / scale, self.low, self.high)
        return clipped

    def support_height(self) -> float:
        """The lowest the hand may go: the workspace floor (1 cm above the table where known)."""
        return float(self.low[2])

    def fixture_at(self, point: np.ndarray, margin: float = 0.03) -> bool:
        """Whether a fixture (a cabinet, a stove: an object with a fixed pose) stands at this xy."""
        for name, entry in self.objects().items():
            if entry.pos is None or f"{name}_pos" in self.state:
                continue
            box = self.box(name)
            local = box.axes.T @ (np.array([point[0], point[1], box.center[2]]) - box.center)
            if np.all(np.abs(local[:2]) <= box.half[:2] + margin):
                return True
        return False

    def tallest_top(self, names: list[str] | None = None) -> float:
        names = names if names is not None else list(self.objects())
        tops = [self.box(n).top for n in names if self.has(n)]
        return max(tops) if tops else float(self.hand[2])


def reach_along(world: World, name: str, direction: np.ndarray) -> float:
    """How far the object's box reaches from its centre along a horizontal direction."""
    return world.box(name).reach(direction)
