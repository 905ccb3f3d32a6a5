"""Scripted ManiSkill3 strategies (PickCube, PushCube, StackCube), from tool state alone.

Each `next_move` reads the privileged state that reset/step returned and decides the phase afresh
(above the object, down, grasp, carry, release), so a retry or a slipped grasp simply re-plans.
Heights are TCP heights in the ManiSkill world frame (table top at z=0; cubes are 4 cm).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.launcher.strategies import Move, NoSkillError, TryReport

CUBE_HALF = 0.02
HOVER = 0.06  # above an object's centre before going down onto it
OPEN, CLOSED = -1.0, 1.0
GRASP_STEPS = 4  # control steps for the Panda's fingers to close on a cube
UP = np.array([0.0, 0.0, 1.0])


def _holding(state: dict[str, Any], cube: np.ndarray) -> bool:
    """Fingers closed on the cube (not on air: then the gap is near zero)."""
    hand = np.asarray(state["hand_pos"])
    gap = state["gripper_opening"]
    return 0.6 * 2 * CUBE_HALF < gap < 1.4 * 2 * CUBE_HALF and np.linalg.norm(hand - cube) < 0.02


def _pick(state: dict[str, Any], cube: np.ndarray) -> Move | None:
    """The next move toward a grasp of `cube`, or None once it is held."""
    hand = np.asarray(state["hand_pos"])
    if state.get("is_grasped", _holding(state, cube)) and state["gripper_opening"] < 0.07:
        return None
    if np.linalg.norm(hand[:2] - cube[:2]) > 0.008:
        if hand[2] < cube[2] + HOVER - 0.02 and state["gripper_opening"] < 0.07:
            # Closed on nothing, or low beside the cube: open and rise before moving over it.
            return Move([*hand[:2].tolist(), float(cube[2] + HOVER)], OPEN, 3, 0.01)
        return Move([*cube[:2].tolist(), float(cube[2] + HOVER)], OPEN, 10, 0.008)
    if hand[2] - cube[2] > 0.006:
        return Move(cube.tolist(), OPEN, 8, 0.004)
    return Move(cube.tolist(), CLOSED, GRASP_STEPS)


class PickCube:
    def next_move(self, state: dict[str, Any]) -> Move:
        cube, goal = np.asarray(state["cube_pos"]), np.asarray(state["goal_pos"])
        move = _pick(state, cube)
        if move is not None:
            return move
        # ManiSkill's success also needs the robot at rest: hold at the goal once there.
        hand = np.asarray(state["hand_pos"])
        near = np.linalg.norm(hand - goal) < 0.01
        return Move(goal.tolist(), CLOSED, 2 if near else 20, None if near else 0.004)


class StackCube:
    def next_move(self, state: dict[str, Any]) -> Move:
        cube_a, cube_b = np.asarray(state["cubeA_pos"]), np.asarray(state["cubeB_pos"])
        hand = np.asarray(state["hand_pos"])
        on_top = cube_b + 2 * CUBE_HALF * UP
        placed = np.linalg.norm(cube_a[:2] - cube_b[:2]) < 0.01 and abs(cube_a[2] - on_top[2]) < 0.006
        if placed:
            # Let go and back off upward: success needs cube A released and at rest.
            if state["gripper_opening"] < 0.075:
                return Move(hand.tolist(), OPEN, 2)
            return Move([*hand[:2].tolist(), float(on_top[2] + HOVER)], OPEN, 3)
        move = _pick(state, cube_a)
        if move is not None:
            return move
        above = on_top + 0.03 * UP
        if np.linalg.norm(hand[:2] - on_top[:2]) > 0.006:
            if hand[2] < above[2] - 0.01:  # lift clear of cube B before moving across
                return Move([*hand[:2].tolist(), float(above[2])], CLOSED, 4, 0.01)
            return Move(above.tolist(), CLOSED, 12, 0.005)
        return Move((on_top + 0.002 * UP).tolist(), CLOSED, 6, 0.003)


class PushCube:
    """Fingers closed, down behind the cube, then push it along the cube-to-goal line."""

    def __init__(self) -> None:
        self.direction: np.ndarray | None = None  # fixed at the first state: the goal is fixed too

    def next_move(self, state: dict[str, Any]) -> Move:
        cube, goal = np.asarray(state["cube_pos"]), np.asarray(state["goal_pos"])
        hand = np.asarray(state["hand_pos"])
        if self.direction is None:
            offset = goal[:2] - cube[:2]
            self.direction = offset / max(float(np.linalg.norm(offset)), 1e-6)
        d = self.direction
        low = CUBE_HALF * 0.75
        behind = np.array([*(cube[:2] - d * (CUBE_HALF + 0.025)), low])
        # How far the hand is along the push line, relative to the cube's back face.
        along = float(np.dot(hand[:2] - cube[:2], d))
        rel = hand[:2] - cube[:2]
        across = float(abs(d[0] * rel[1] - d[1] * rel[0]))  # distance from the push line (2-D cross product)
        in_line = across < 0.012 and along < -CUBE_HALF and hand[2] < 3 * CUBE_HALF
        if not in_line:
            if np.linalg.norm(hand[:2] - behind[:2]) > 0.01:
                return Move([*behind[:2].tolist(), 0.08], CLOSED, 10, 0.01)
            return Move(behind.tolist(), CLOSED, 6, 0.005)
        # Push the cube's centre a little past the goal region's centre line.
        finish = goal[:2] - d * (CUBE_HALF + 0.035)
        return Move([*finish.tolist(), low], CLOSED, 10, 0.004)


class _Fresh:
    """A strategy rebuilt at every try: its phase is re-derived from the state anyway."""

    def __init__(self, factory: Any) -> None:
        self._factory = factory
        self._current = factory()

    def start(self, opening: dict[str, Any], attempt: int, previous: TryReport | None) -> None:
        self._current = self._factory()

    def next_move(self, state: dict[str, Any]) -> Move:
        return self._current.next_move(state)


_STRATEGIES = {"PickCube-v1": PickCube, "PushCube-v1": PushCube, "StackCube-v1": StackCube}


def covers(task: str) -> bool:
    return task in _STRATEGIES


def ManiSkillScripted(task: str) -> Any:
    """The strategy for a ManiSkill task id (e.g. "PickCube-v1")."""
    if task not in _STRATEGIES:
        raise NoSkillError(f"no scripted skill for ManiSkill {task!r}; have: {', '.join(sorted(_STRATEGIES))}")
    return _Fresh(_STRATEGIES[task])
