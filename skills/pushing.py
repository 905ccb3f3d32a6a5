"""Pushing an object along the table to a goal point: from behind it, or, where a fixture stands
behind it, pressed down into it and dragged (a plate pushed toward a cabinet's side)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from faea.contract.skills import FailureReason
from faea.skills import Move
from faea.skills.constants import CLOSED, TRANSIT_ANGLE
from faea.skills.failure import Failure
from faea.skills.grasping import palm_clear
from faea.skills.pick_place import Where, chain
from faea.skills.world import World, reach_along, unit, wrap

DRAG_PACE = 0.03  # a drag moves the pressing fingers this far per waypoint (not at the controller's full speed)
DRAG_PIECES = 16  # ... in at most this many waypoints: with the approach, one step call (20 waypoints at most)


@dataclass
class Push:
    """Slide an object along the table until its centre is within `tolerance` of a goal point.

    The closed fingers, side by side across the push, start just behind the object on the line
    from it to the goal, low enough to meet its side; each push is re-aimed from where the object
    got to.
    """

    name: str
    where: Where
    tolerance: float = 0.015
    pushes: int = 5
    failed: Failure | None = None
    done: int = 0
    legs: list[np.ndarray] | None = None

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
        start = center[:2] - direction[:2] * (reach_along(world, self.name, direction) + 0.025)
        return world.fixture_at(start)

    def next_move(self, world: World) -> Move | None:
        final, _ = self.where(world)
        if self.legs is None:
            self.legs = self._legs(world, final)
        goal = self.legs[0]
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
        self.done += 1
        direction = unit(offset)
        if self._start_blocked(world, center, goal):
            return self._drag(world, center, goal)
        reach = reach_along(world, self.name, direction)
        box = world.box(self.name)
        z = max(world.support_height(), box.bottom + min(0.02, (box.top - box.bottom) / 2))
        start = np.array([*(center[:2] - direction[:2] * (reach + 0.025)), z])
        end = np.array([*(goal[:2] - direction[:2] * (reach + 0.012)), z])
        hover = max(float(world.hand[2]), box.top + 0.06)
        orientation = world.down(world.closing_yaw(np.cross([0.0, 0.0, 1.0], direction)))
        segments = [
            Move(world.clip(np.array([*world.hand[:2], hover])), CLOSED, 40, 0.02),
            Move(
                world.clip(np.array([*start[:2], hover])), CLOSED, 80, 0.01, orientation, angle_tolerance=TRANSIT_ANGLE
            ),
            Move(world.clip(start), CLOSED, 60, 0.006, orientation),
            Move(world.clip(end), CLOSED, 120, 0.005, orientation),
            Move(world.clip(end + np.array([0.0, 0.0, 0.05])), CLOSED, 30, 0.01, orientation),
        ]
        return chain(segments)

    def _drag(self, world: World, center: np.ndarray, goal: np.ndarray) -> Move:
        """Where nothing can get behind it: press the closed fingers down into it as low as the
        workspace lets them (onto a plate's floor, inside its rim) and drag it along `DRAG_PACE` per
        waypoint. Pressed on its top and dragged at the controller's full speed, the fingers ride up
        over a low rim and leave the object behind (a plate moved about a centimetre per drag so)."""
        box = world.box(self.name)
        press = np.array([center[0], center[1], max(world.support_height(), box.bottom + 0.003)])
        hover = max(float(world.hand[2]), box.top + 0.06)
        end = np.array([goal[0], goal[1], press[2]])
        pieces = min(DRAG_PIECES, max(1, int(np.ceil(float(np.linalg.norm(end - press)) / DRAG_PACE))))
        drag = [Move(world.clip(press + (end - press) * (k + 1) / pieces), CLOSED, 15, 0.01) for k in range(pieces)]
        # The hand turned so that its palm comes down clear of the fixture that blocks the push (the
        # palm reaches `PALM_ALONG` either side along the closing direction: a fixture a few
        # centimetres beyond the object's edge lies under it at the reset yaw, not a quarter turn off).
        yaws = [wrap(world.reset_yaw + turn) for turn in (0.0, 90.0, -90.0)]
        yaw = next((y for y in yaws if palm_clear(world, self.name, press, world.closing_direction(y))), yaws[0])
        orientation = world.down(yaw)
        return chain([
            Move(world.clip(np.array([*world.hand[:2], hover])), CLOSED, 40, 0.02),
            Move(world.clip(np.array([*press[:2], hover])), CLOSED, 80, 0.01, orientation, angle_tolerance=TRANSIT_ANGLE),
            Move(world.clip(press), CLOSED, 40, None, orientation),
            *drag,
            Move(world.clip(end + np.array([0.0, 0.0, 0.06])), CLOSED, 30, 0.01),
        ])  # fmt: skip
