"""A fast fake simulator with no physics, for server and client tests.

A point hand moves toward its target at a bounded speed and turns toward its commanded
orientation at a bounded rate; closing the gripper near the cube grasps it; the task succeeds
when the cube rests within 3 cm of the goal. A fixed post stands in the workspace: the hand
cannot enter it (a target inside it stalls). For the safety supervisor the fake reports contact
forces from a toy model (`robot_contact_forces`); it has no depth cameras. Fault tasks make the worker misbehave on purpose,
so crash handling is tested for real: on their third control step ``crash`` kills the process
with SIGSEGV, ``hang`` never returns, ``unstable`` reports diverged physics, ``bug`` raises an
unexpected Python exception (an adapter bug, not a simulator failure); ``fail-start``
cannot be built at all; ``flood`` answers with 8 MB replies once it has moved (every state then
carries a ``payload``), so a worker can be stopped halfway through sending one; ``loud`` fails
its third control step with an 8 MB message; ``slow`` is
pick-place whose every control step takes `_SLOW_STEP_S` of wall time, so that a long call can be
cancelled halfway (its physics, and so its replay, are pick-place's).
"""

from __future__ import annotations

import os
import signal
import time
from typing import Any

import numpy as np

from faea.adapters.base import (
    Action,
    ActionSpec,
    Adapter,
    StepInfo,
    TaskInfo,
    find_task,
    rounded,
)
from faea.adapters.sensing import Contact
from faea.contract.errors import SimulatorError
from faea.contract.rotations import rpy, rpy_to_matrix, step_toward

_LOW = (-0.3, -0.3, 0.0)
_HIGH = (0.3, 0.3, 0.4)
_MAX_SPEED = 0.02  # metres per control step
_MAX_TURN = 15.0  # degrees per control step
_GRASP_RADIUS = 0.02
_GOAL_RADIUS = 0.03
_CUBE_HALF = 0.02
_FAULT_STEP = 3
_CONTROL_HZ = 20.0
_POST_CENTRE = np.array([-0.2, 0.1, 0.2])  # off every straight path from the start to a corner
_POST_HALF = np.array([0.03, 0.03, 0.2])
_HAND_DOWN = (180.0, 0.0, 0.0)
# The toy contact model: the table (z = 0) pushes back with _REST_FORCE on a hand resting on it,
# plus _IMPACT newtons per m/s of downward speed in the step that arrived; the post with _POST_FORCE.
_REST_FORCE = 2.0
_IMPACT = 400.0
_POST_FORCE = 5.0
_CUBE_WEIGHT = 0.5

TASKS = [
    TaskInfo("pick-place", "pick up the cube and place it at the goal", "fake"),
    TaskInfo("reach", "move the hand to the goal", "fake"),
    TaskInfo("crash", "fault injection: the simulator segfaults on its third control step", "faults"),
    TaskInfo("hang", "fault injection: the third control step never returns", "faults"),
    TaskInfo("unstable", "fault injection: the third control step reports diverged physics", "faults"),
    TaskInfo("bug", "fault injection: the third control step raises an unexpected Python exception", "faults"),
    TaskInfo("fail-start", "fault injection: the simulator cannot be built", "faults"),
    TaskInfo("flood", "fault injection: after the first control step every state carries 8 MB", "faults"),
    TaskInfo("loud", "fault injection: the third control step fails with an 8 MB error message", "faults"),
    TaskInfo("slow", "pick up the cube and place it at the goal (every control step takes 20 ms)", "faults"),
]
_SLOW_STEP_S = 0.02
_FLOOD_BYTES = 8 << 20


def _inside_post(point: np.ndarray) -> bool:
    return bool(np.all(np.abs(point - _POST_CENTRE) < _POST_HALF))


class FakeAdapter:
    cameras = ("top",)
    settles = False
    clean_reset = True  # reset(seed) equals a new simulator's, bit for bit (tests/server/test_pool.py)

    def __init__(self, task: TaskInfo, max_episode_steps: int | None = None) -> None:
        if task.id == "fail-start":
            raise SimulatorError("the fake 'fail-start' task cannot build its scene (fault injection)")
        self.task = task
        self.action_spec = ActionSpec(
            frame="world frame of the fake table, z up, table surface at z=0",
            position_low=_LOW,
            position_high=_HIGH,
            control_hz=_CONTROL_HZ,
            max_episode_steps=max_episode_steps or 400,
            max_step_m=_MAX_SPEED,
            orientation_control=True,
            max_turn_deg_per_step=_MAX_TURN,
            closing_axis=(1.0, 0.0, 0.0),
            closing_steps=1,
            notes="any orientation; a post stands in the workspace",
        )
        self.reset(0)

    def reset(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self._hand = np.array([0.0, 0.0, 0.2])
        self._rotation = rpy_to_matrix(_HAND_DOWN)
        self._hold = self._rotation.copy()
        self._cube = np.array([*rng.uniform(-0.15, 0.15, 2), _CUBE_HALF])
        self._goal = np.array([*rng.uniform(-0.15, 0.15, 2), _CUBE_HALF if self.task.id != "reach" else 0.15])
        self._cube_yaw = float(rng.uniform(-90.0, 90.0))
        self._descent = 0.0  # m/s downward in the last step
        self._gripper = -1.0
        self._held = False
        self._steps = 0
        self._cube_speed = 0.0

    def apply(self, action: Action) -> StepInfo:
        delta = np.asarray(action.position, dtype=np.float64) - self._hand
        distance = float(np.linalg.norm(delta))
        if distance > _MAX_SPEED:
            delta *= _MAX_SPEED / distance
        if action.orientation is not None:
            self._hold = rpy_to_matrix(action.orientation)
        return self.apply_native((*delta, float(action.gripper)))

    def apply_native(self, native: Any) -> StepInfo:
        """One step of the fake's native action: a hand displacement (metres) and the gripper."""
        self._steps += 1
        if self._steps == _FAULT_STEP:
            self._inject_fault()
        if self.task.id == "slow":
            time.sleep(_SLOW_STEP_S)
        *moved, gripper = (float(v) for v in native)
        delta = np.asarray(moved, dtype=np.float64)
        self._descent = 0.0
        if not _inside_post(self._hand + delta):  # the post blocks the hand: it stays where it is
            self._hand = self._hand + delta
            self._descent = max(0.0, -float(delta[2])) * _CONTROL_HZ
        self._rotation = step_toward(self._rotation, self._hold, _MAX_TURN)
        self._gripper = gripper
        if self._gripper > 0.5 and np.linalg.norm(self._hand - self._cube) < _GRASP_RADIUS:
            self._held = True
        elif self._gripper <= 0.5:
            self._held = False
        before = self._cube.copy()
        if self._held:
            self._cube = self._hand.copy()
        else:
            self._cube[2] = _CUBE_HALF  # an unheld cube falls back onto the table
        self._cube_speed = float(np.linalg.norm(self._cube - before)) * _CONTROL_HZ
        return StepInfo(success=self.success(), native=(*(float(v) for v in delta), self._gripper))

    def sim_state(self) -> np.ndarray:
        """Hand, its rotation and held rotation, cube, goal, gripper, grasp, step count."""
        extra = [self._gripper, float(self._held), float(self._steps), self._cube_speed]
        return np.concatenate([self._hand, self._rotation.ravel(), self._hold.ravel(), self._cube, self._goal, extra])

    def set_sim_state(self, state: Any) -> None:
        values = np.asarray(state, dtype=np.float64)
        if values.size != 31:
            raise SimulatorError(f"a fake state has 31 numbers, got {values.size}")
        self._hand = values[0:3].copy()
        self._rotation, self._hold = values[3:12].reshape(3, 3).copy(), values[12:21].reshape(3, 3).copy()
        self._cube, self._goal = values[21:24].copy(), values[24:27].copy()
        self._gripper, self._held, self._steps = float(values[27]), bool(values[28]), int(values[29])
        self._cube_speed = float(values[30])

    def env_description(self) -> dict[str, Any]:
        return {"env_name": self.task.id, "env_type": 2, "env_kwargs": {"benchmark": "fake"}, "robot": "point"}

    def _inject_fault(self) -> None:
        if self.task.id == "crash":
            os.kill(os.getpid(), signal.SIGSEGV)
        elif self.task.id == "hang":
            while True:
                time.sleep(3600)
        elif self.task.id == "unstable":
            raise SimulatorError("physics diverged (simulated instability in the fake 'unstable' task)")
        elif self.task.id == "bug":
            raise ZeroDivisionError("float division by zero (a bug injected into the fake 'bug' task)")
        elif self.task.id == "loud":
            raise SimulatorError("the fake 'loud' task failed: " + "x" * _FLOOD_BYTES)

    def state(self) -> dict[str, Any]:
        state: dict[str, Any] = {
            "hand_pos": rounded(self._hand),
            "hand_rpy": rpy(self._rotation),
            "gripper_closed": self._held or self._gripper > 0.5,
        }
        if self.task.id != "reach":
            state["cube_pos"] = rounded(self._cube)
            state["cube_rpy"] = [0.0, 0.0, round(self._cube_yaw, 1)]
        state["goal_pos"] = rounded(self._goal)
        if self.task.id == "flood" and self._steps:
            state["payload"] = "x" * _FLOOD_BYTES
        return state

    def scene(self) -> dict[str, Any]:
        objects: dict[str, Any] = {
            "post": {"size": rounded(_POST_HALF), "center": [0.0, 0.0, 0.0], "pos": rounded(_POST_CENTRE)}
        }
        if self.task.id != "reach":
            objects["cube"] = {"size": [_CUBE_HALF] * 3, "center": [0.0, 0.0, 0.0]}
        thing = "the hand" if self.task.id == "reach" else "the cube"
        return {
            "geometry": {"objects": objects},
            "goal": {
                "success": f"{thing} within {_GOAL_RADIUS} m of goal_pos",
                "thresholds": {"distance_m": _GOAL_RADIUS},
            },
        }

    def object_speeds(self) -> dict[str, float]:
        return {} if self.task.id == "reach" else {"cube": self._cube_speed}

    def contacts(self) -> dict[str, float]:
        """The post, when the hand presses against it (the fake has no forces: 1 N means touching)."""
        near = np.all(np.abs(self._hand - _POST_CENTRE) < _POST_HALF + _MAX_SPEED)
        return {"post": 1.0} if near else {}

    def robot_contact_forces(self) -> list[Contact]:
        """The toy model's forces (see the constants): the table, the post, a held cube's weight."""
        contacts = []
        if self._hand[2] <= 0.001:
            contacts.append(Contact("table", _REST_FORCE + _IMPACT * self._descent, True))
        if self.contacts():
            contacts.append(Contact("post", _POST_FORCE, True))
        if self._held:
            contacts.append(Contact("cube", _CUBE_WEIGHT, False))
        return contacts

    def hand_position(self) -> np.ndarray:
        return self._hand.copy()

    def hand_rotation(self) -> np.ndarray:
        return self._rotation.copy()

    def success(self) -> bool:
        tracked = self._hand if self.task.id == "reach" else self._cube
        return bool(np.linalg.norm(tracked - self._goal) < _GOAL_RADIUS)

    def render(self, camera: str, width: int, height: int, quality: str = "interactive") -> np.ndarray:
        """A top-down sketch: goal green, cube red, post grey, hand blue (brighter when closed)."""
        image = np.full((height, width, 3), 235, dtype=np.uint8)
        ys, xs = np.mgrid[0:height, 0:width]

        def pixel(position: np.ndarray) -> tuple[float, float]:
            u = (position[0] - _LOW[0]) / (_HIGH[0] - _LOW[0]) * (width - 1)
            v = (1 - (position[1] - _LOW[1]) / (_HIGH[1] - _LOW[1])) * (height - 1)
            return u, v

        def disc(position: np.ndarray, radius_px: float, colour: tuple[int, int, int]) -> None:
            u, v = pixel(position)
            image[(xs - u) ** 2 + (ys - v) ** 2 <= radius_px**2] = colour

        scale = min(width, height) / 40
        low, high = pixel(_POST_CENTRE - _POST_HALF), pixel(_POST_CENTRE + _POST_HALF)
        image[(xs >= low[0]) & (xs <= high[0]) & (ys >= high[1]) & (ys <= low[1])] = (140, 140, 140)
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

    def make(self, task_id: str, max_episode_steps: int | None = None) -> Adapter:
        return FakeAdapter(find_task(TASKS, task_id, self.name), max_episode_steps)
