"""MetaWorld v3 (50 Sawyer tasks) behind the adapter contract.

MetaWorld's native action is a 4-vector in [-1, 1]: a mocap displacement (scaled by the env's
``action_scale``, 1 cm) and a grab effort. We expose an absolute end-effector target instead and
close the loop on the measured hand position, exactly as MetaWorld's own expert policies do
(``metaworld.policies.move``): native = clip(gain * (target - hand), -1, 1). The mocap then
integrates the error, so the hand settles on the target with no steady-state offset.
"""

from __future__ import annotations

import os
from typing import Any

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
from faea.adapters.mujoco_render import FrameRenderer

# These fixed cameras are mounted upside down in MetaWorld's XML: their images are turned 180°.
_INVERTED_CAMERAS = frozenset({"corner", "corner2", "corner3", "corner4"})

# Proportional gain from hand error (m) to native action, as in most MetaWorld expert policies.
POSITION_GAIN = 10.0

# Difficulty categories of Seo et al. (2022), which the FAEA paper reports MetaWorld by.
_CATEGORIES = {
    "easy": (
        "button-press-v3 button-press-topdown-v3 button-press-topdown-wall-v3 button-press-wall-v3 "
        "coffee-button-v3 dial-turn-v3 door-close-v3 door-lock-v3 door-open-v3 door-unlock-v3 "
        "drawer-close-v3 drawer-open-v3 faucet-close-v3 faucet-open-v3 handle-press-v3 "
        "handle-press-side-v3 handle-pull-v3 handle-pull-side-v3 lever-pull-v3 plate-slide-v3 "
        "plate-slide-back-v3 plate-slide-back-side-v3 plate-slide-side-v3 reach-v3 reach-wall-v3 "
        "window-close-v3 window-open-v3 peg-unplug-side-v3"
    ),
    "medium": (
        "basketball-v3 bin-picking-v3 box-close-v3 coffee-pull-v3 coffee-push-v3 hammer-v3 "
        "peg-insert-side-v3 push-wall-v3 soccer-v3 sweep-v3 sweep-into-v3"
    ),
    "hard": "assembly-v3 hand-insert-v3 pick-out-of-hole-v3 pick-place-v3 push-v3 push-back-v3",
    "very_hard": "shelf-place-v3 disassemble-v3 stick-pull-v3 stick-push-v3 pick-place-wall-v3",
}
CATEGORY_OF = {task: category for category, names in _CATEGORIES.items() for task in names.split()}

INSTRUCTIONS = {
    "assembly-v3": "pick up the nut and place it onto the peg",
    "basketball-v3": "pick up the ball and dunk it into the basket",
    "bin-picking-v3": "pick the cube from one bin and place it into the other bin",
    "box-close-v3": "pick up the box lid and place it onto the box",
    "button-press-topdown-v3": "press the button from the top",
    "button-press-topdown-wall-v3": "press the button from the top, with a short wall in the way",
    "button-press-v3": "press the button from the front",
    "button-press-wall-v3": "press the button from the front, with a short wall in the way",
    "coffee-button-v3": "push the button on the coffee machine",
    "coffee-pull-v3": "pull the mug out from under the coffee machine to the goal",
    "coffee-push-v3": "push the mug under the coffee machine to the goal",
    "dial-turn-v3": "rotate the dial 180 degrees",
    "disassemble-v3": "pick the nut off the peg",
    "door-close-v3": "close the door with its revolving joint",
    "door-lock-v3": "lock the door by rotating the lock clockwise",
    "door-open-v3": "open the door with its revolving joint",
    "door-unlock-v3": "unlock the door by rotating the lock counter-clockwise",
    "drawer-close-v3": "push the drawer closed",
    "drawer-open-v3": "pull the drawer open",
    "faucet-close-v3": "rotate the faucet handle clockwise to close it",
    "faucet-open-v3": "rotate the faucet handle counter-clockwise to open it",
    "hammer-v3": "hammer the screw (nail) into the wall",
    "hand-insert-v3": "insert the gripper into the hole",
    "handle-press-side-v3": "press the handle down sideways",
    "handle-press-v3": "press the handle down",
    "handle-pull-side-v3": "pull the handle up sideways",
    "handle-pull-v3": "pull the handle up",
    "lever-pull-v3": "pull the lever up",
    "peg-insert-side-v3": "insert the peg sideways into the hole",
    "peg-unplug-side-v3": "unplug the peg sideways from the hole",
    "pick-out-of-hole-v3": "pick up the peg out of the hole and lift it to the goal",
    "pick-place-v3": "pick up the puck and place it at the goal",
    "pick-place-wall-v3": "pick up the puck and place it at the goal, over a wall",
    "plate-slide-back-side-v3": "slide the plate sideways back out of the cabinet",
    "plate-slide-back-v3": "slide the plate back out of the cabinet",
    "plate-slide-side-v3": "slide the plate sideways into the cabinet",
    "plate-slide-v3": "slide the plate into the cabinet",
    "push-back-v3": "push the puck back to the goal",
    "push-v3": "push the puck to the goal",
    "push-wall-v3": "push the puck to the goal, around a wall",
    "reach-v3": "reach the goal position with the hand",
    "reach-wall-v3": "reach the goal position with the hand, over a wall",
    "shelf-place-v3": "pick up the puck and place it onto the shelf",
    "soccer-v3": "kick the soccer ball into the goal",
    "stick-pull-v3": "grasp the stick and use it to pull the box to the goal",
    "stick-push-v3": "grasp the stick and use it to push the box to the goal",
    "sweep-into-v3": "sweep the puck into the hole",
    "sweep-v3": "sweep the puck off the table",
    "window-close-v3": "push the window closed",
    "window-open-v3": "push the window open",
}


def import_metaworld() -> Any:
    # MuJoCo picks its GL backend at import: EGL renders offscreen on Mesa's CPU driver, with no
    # display. A user's explicit MUJOCO_GL wins.
    os.environ.setdefault("MUJOCO_GL", "egl")
    import metaworld

    return metaworld


def _catalogue() -> list[TaskInfo]:
    metaworld = import_metaworld()

    return [
        TaskInfo(
            name, INSTRUCTIONS.get(name, name.removesuffix("-v3").replace("-", " ")), CATEGORY_OF.get(name, "other")
        )
        for name in metaworld.ALL_V3_ENVIRONMENTS
    ]


class MetaWorldAdapter:
    def __init__(self, task: TaskInfo) -> None:
        metaworld = import_metaworld()
        self.task = task
        env = metaworld.ALL_V3_ENVIRONMENTS[task.id]()
        # Privileged, seeded variant: the goal is observable and every reset draws object and goal
        # positions from the env's own generator, which `reset(seed)` re-seeds.
        env._partially_observable = False
        env._freeze_rand_vec = False
        env.seeded_rand_vec = True
        env._set_task_called = True
        env.__dict__.pop("sawyer_observation_space", None)  # cached with the goal hidden
        self._env = env
        model = env.model
        names = [model.camera(i).name for i in range(model.ncam)]
        # "corner" (the view MetaWorld's own videos use) first: record and replay film the first camera.
        self.cameras = tuple(sorted(names, key=lambda name: name != "corner"))
        self.action_spec = ActionSpec(
            frame="MetaWorld world frame (metres): x to the robot's right, y away from the robot base, z up",
            position_low=tuple(float(v) for v in env.mocap_low),
            position_high=tuple(float(v) for v in env.mocap_high),
            control_hz=round(1.0 / (model.opt.timestep * env.frame_skip), 3),
            max_episode_steps=int(env.max_path_length),
            notes="the hand moves at most 1 cm per axis per control step; quaternions are [w, x, y, z]",
        )
        self._frames = FrameRenderer(model)
        self._obs = np.zeros(39)
        self._success = False
        self.reset(0)

    def reset(self, seed: int) -> None:
        self._env.seed(seed)
        obs, _ = self._env.reset()
        self._obs = np.asarray(obs, dtype=np.float64)
        self._success = False

    def apply(self, action: Action) -> StepInfo:
        hand = self._obs[:3]
        delta = np.clip(POSITION_GAIN * (np.asarray(action.position) - hand), -1.0, 1.0)
        native = np.array([*delta, np.clip(action.gripper, -1.0, 1.0)], dtype=np.float32)
        obs, _reward, _terminated, _truncated, info = self._env.step(native)
        if self._env._did_see_sim_exception:
            raise SimulatorError("MuJoCo reported unstable physics (the simulation diverged)")
        self._obs = np.asarray(obs, dtype=np.float64)
        self._success = bool(info["success"])
        return StepInfo(success=self._success, extra={"near_object": float(info.get("near_object", 0.0))})

    def state(self) -> dict[str, Any]:
        obs = self._obs
        state: dict[str, Any] = {
            "hand_pos": rounded(obs[0:3]),
            "gripper_opening": rounded(obs[3], 3),
            "object_pos": rounded(obs[4:7]),
            "object_quat": rounded(obs[7:11]),
        }
        if np.any(obs[11:18] != 0.0):  # MetaWorld pads a missing second object with zeros
            state["object2_pos"] = rounded(obs[11:14])
            state["object2_quat"] = rounded(obs[14:18])
        state["goal_pos"] = rounded(self._env._target_pos)
        return state

    def hand_position(self) -> np.ndarray:
        return self._obs[:3].copy()

    def success(self) -> bool:
        return self._success

    def render(self, camera: str, width: int, height: int) -> np.ndarray:
        image = self._frames.render(self._env.data, camera, width, height)
        return np.ascontiguousarray(image[::-1, ::-1]) if camera in _INVERTED_CAMERAS else image

    def close(self) -> None:
        self._frames.close()
        self._env.close()


class MetaWorldBenchmark:
    name = "metaworld"

    def __init__(self) -> None:
        self._tasks = _catalogue()

    def tasks(self) -> list[TaskInfo]:
        return list(self._tasks)

    def make(self, task_id: str) -> Adapter:
        return MetaWorldAdapter(find_task(self._tasks, task_id, self.name))
