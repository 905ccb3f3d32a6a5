"""A fast fake simulator with no physics, for server and client tests.

A point hand moves toward its target at a bounded speed; closing the gripper near the cube
grasps it; the task succeeds when the cube rests within 3 cm of the goal. Fault tasks make the
worker misbehave on purpose, so crash handling is tested for real: on their third control step
``crash`` kills the process with SIGSEGV, ``hang`` never returns, ``unstable`` reports diverged
physics; ``fail-start`` cannot be built at all.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np

from faea.adapters.base import (
    Action,
    ActionSpec,
    Adapter,
    SimulatorError,
    StepInfo,
    TaskInfo,
    find_task,
    rounded,
)

_LOW = (-0.3, -0.3, 0.0)
_HIGH = (0.3, 0.3, 0.4)
_MAX_SPEED = 0.02  # metres per control step
_GRASP_RADIUS = 0.02
_GOAL_RADIUS = 0.03
_FAULT_STEP = 3

TASKS = [
    TaskInfo("pick-place", "pick up the cube and place it at the goal", "fake"),
    TaskInfo("reach", "move the hand to the goal", "fake"),
    TaskInfo("crash", "fault injection: the simulator segfaults on its third control step", "faults"),
    TaskInfo("hang", "fault injection: the third control step never returns", "faults"),
    TaskInfo("unstable", "fault injection: the third control step reports diverged physics", "faults"),
    TaskInfo("fail-start", "fault injection: the simulator cannot be built", "faults"),
]


class FakeAdapter:
    cameras = ("top",)

    def __init__(self, task: TaskInfo) -> None:
        if task.id == "fail-start":
            raise SimulatorError("the fake 'fail-start' task cannot build its scene (fault injection)")
        self.task = task
        self.action_spec = ActionSpec(
            frame="world frame of the fake table, z up, table surface at z=0",
            position_low=_LOW,
            position_high=_HIGH,
            control_hz=20.0,
            max_episode_steps=400,
            notes=f"the hand moves at most {_MAX_SPEED} m per control step",
        )
        self.reset(0)

    def reset(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self._hand = np.array([0.0, 0.0, 0.2])
        self._cube = np.array([*rng.uniform(-0.15, 0.15, 2), 0.02])
        self._goal = np.array([*rng.uniform(-0.15, 0.15, 2), 0.02 if self.task.id != "reach" else 0.15])
        self._gripper = -1.0
        self._held = False
        self._steps = 0

    def apply(self, action: Action) -> StepInfo:
        self._steps += 1
        if self._steps == _FAULT_STEP:
            self._inject_fault()
        delta = np.asarray(action.position, dtype=np.float64) - self._hand
        distance = float(np.linalg.norm(delta))
        if distance > _MAX_SPEED:
            delta *= _MAX_SPEED / distance
        self._hand = self._hand + delta
        self._gripper = float(action.gripper)
        if self._gripper > 0.5 and np.linalg.norm(self._hand - self._cube) < _GRASP_RADIUS:
            self._held = True
        elif self._gripper <= 0.5:
            self._held = False
        if self._held:
            self._cube = self._hand.copy()
        else:
            self._cube[2] = 0.02  # an unheld cube falls back onto the table
        return StepInfo(success=self.success())

    def _inject_fault(self) -> None:
        if self.task.id == "crash":
            os.kill(os.getpid(), signal.SIGSEGV)
        elif self.task.id == "hang":
            while True:
                time.sleep(3600)
        elif self.task.id == "unstable":
            raise SimulatorError("physics diverged (simulated instability in the fake 'unstable' task)")

    def state(self) -> dict[str, object]:
        state: dict[str, object] = {
            "hand_pos": rounded(self._hand),
            "gripper_closed": self._held or self._gripper > 0.5,
        }
        if self.task.id != "reach":
            state["cube_pos"] = rounded(self._cube)
        state["goal_pos"] = rounded(self._goal)
        return state

    def hand_position(self) -> np.ndarray:
        return self._hand.copy()

    def success(self) -> bool:
        tracked = self._hand if self.task.id == "reach" else self._cube
        return bool(np.linalg.norm(tracked - self._goal) < _GOAL_RADIUS)

    def render(self, camera: str, width: int, height: int) -> np.ndarray:
        """A top-down sketch: goal green, cube red, hand blue (brighter when closed)."""
        image = np.full((height, width, 3), 235, dtype=np.uint8)
        ys, xs = np.mgrid[0:height, 0:width]

        def disc(position: np.ndarray, radius_px: float, colour: tuple[int, int, int]) -> None:
            u = (position[0] - _LOW[0]) / (_HIGH[0] - _LOW[0]) * (width - 1)
            v = (1 - (position[1] - _LOW[1]) / (_HIGH[1] - _LOW[1])) * (height - 1)
            image[(xs - u) ** 2 + (ys - v) ** 2 <= radius_px**2] = colour

        scale = min(width, height) / 40
        disc(self._goal, 2 * scale, (60, 170, 60))
        if self.task.id != "reach":
            disc(self._cube, 1.2 * scale, (200, 50, 50))
        disc(self._hand, (0.6 + self._hand[2]) * scale, (40, 60, 220 if self._gripper > 0.5 else 150))
        return image

    def close(self) -> None:
        pass


class FakeBenchmark:
    name = "fake"

    def tasks(self) -> list[TaskInfo]:
        return list(TASKS)

    def make(self, task_id: str) -> Adapter:
        return FakeAdapter(find_task(TASKS, task_id, self.name))
