"""Tiny policies for `faea eval`'s tests: functions of a `faea/Sim-v0` observation, as a user writes them."""

from __future__ import annotations

from typing import Any

import numpy as np

DOWN = [180.0, 0.0, 0.0]  # the fake's hand pointing down


def fake(observation: dict[str, Any]) -> np.ndarray:
    """The fake's pick-place, reactively: to the cube open, close on it, carry it to the goal. On the fake's
    reach (no cube) it holds still, so that a rollout fails at the episode limit."""
    hand = observation["hand_pos"]
    if "cube_pos" not in observation:
        return np.array([*hand, *DOWN, -1.0])
    cube, goal = observation["cube_pos"], observation["goal_pos"]
    if np.linalg.norm(hand - cube) < 0.015:
        return np.array([*(goal if observation["gripper_closed"][0] else cube), *DOWN, 1.0])
    return np.array([*cube, *DOWN, -1.0])


def reach(observation: dict[str, Any]) -> dict[str, Any]:
    """MetaWorld's reach, as the `step` tool takes an action: the hand to the goal."""
    return {"target": observation["goal_pos"].tolist(), "gripper": 0.0}


def wrong_size(observation: dict[str, Any]) -> list[float]:
    return [0.0, 0.0, 0.1]
