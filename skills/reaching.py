"""Reaching a point with the hand: over whatever stands between, then onto it, and held there."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from faea.contract.skills import FailureReason
from faea.skills import Chain, move
from faea.skills.constants import OPEN
from faea.skills.failure import Failure
from faea.skills.handling import rise_first
from faea.skills.world import World

CLEAR = 0.05  # the hand crosses this far above the higher of its start and the target (a wall between)


@dataclass
class Reach:
    """Bring the hand to the target's point (a region or goal point, as the state has it now) and hold it."""

    target: str
    tolerance: float = 0.01
    gripper: float = OPEN
    failed: Failure | None = None
    tries: int = 0

    def next_move(self, world: World) -> Chain | None:
        point = world.pos(self.target)
        if float(np.linalg.norm(world.hand - point)) <= self.tolerance:
            return None
        if self.tries >= 2:
            distance = float(np.linalg.norm(world.hand - point))
            detail = f"the hand stopped {distance:.3f} m from {self.target}"
            self.failed = Failure(FailureReason.UNREACHABLE, detail, self.target)
            return None
        self.tries += 1
        high = max(float(world.hand[2]), float(point[2])) + CLEAR
        return [
            *rise_first(world, high, self.gripper),
            move(world.clip(np.array([*point[:2], high])), self.gripper, 120, 0.01),
            move(world.clip(point), self.gripper, 80, self.tolerance * 0.5),
            move(world.clip(point), self.gripper, 3),
        ]
