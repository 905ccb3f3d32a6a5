"""The fake benchmark's pick-and-place, from tool state alone."""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.contract import ResetResult
from faea.skills import Chain, TryReport, move
from faea.skills.failure import Failure


def covers(task: str) -> bool:
    return True  # every fake task has a cube (or a goal) to move to; the fault tasks fail on their own


class FakePickPlace:
    """Above the cube, down, grasp, lift, over the goal, down, release."""

    def __init__(self, task: str) -> None:
        self.task = task
        self.failure: Failure | None = None  # never: the plan has no skill that gives up
        self.notes: list[str] = []

    def start(self, opening: ResetResult, attempt: int, previous: TryReport | None) -> None:
        pass

    def next_move(self, state: dict[str, Any]) -> Chain:
        hand, goal = np.asarray(state["hand_pos"]), np.asarray(state["goal_pos"])
        if self.task == "reach" or "cube_pos" not in state:
            return [move(goal.tolist(), -1.0, 50, 0.002)]
        cube = np.asarray(state["cube_pos"])
        held = state["gripper_closed"] and np.linalg.norm(hand - cube) < 0.005
        if not held:
            if np.linalg.norm(hand[:2] - cube[:2]) > 0.005:
                return [move([*cube[:2].tolist(), 0.1], -1.0, 50, 0.002)]
            if hand[2] - cube[2] > 0.005:
                return [move(cube.tolist(), -1.0, 50, 0.002)]
            return [move(cube.tolist(), 1.0, 2)]
        return [move(goal.tolist(), 1.0, 50, 0.002)]
