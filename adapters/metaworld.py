"""MetaWorld v3 (50 Sawyer tasks) behind the adapter contract.

MetaWorld's native action is a 4-vector in [-1, 1]: a mocap displacement (scaled by the env's
``action_scale``, 1 cm) and a grab effort. We expose an absolute end-effector target instead and
close the loop on the measured hand position, as MetaWorld's own expert policies do
(``metaworld.policies.move``), with damping: native = clip(25 (target - hand) - 50 (hand motion in
the last step), -1, 1). The mocap then integrates the error, so the hand settles on the target
with no steady-state offset.

The Sawyer hand is a position-only mocap: its orientation cannot be commanded. Object rotations
are reported as ``*_rpy``; MetaWorld's observation holds them as quaternions in two orders
(`_quaternion_order`), converted here.

The catalogue is static (`metaworld_tasks.INSTRUCTIONS`), so listing tasks imports nothing; a test checks it
against ``metaworld.ALL_V3_ENVIRONMENTS``.
"""

from __future__ import annotations

import inspect
import os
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
from faea.adapters.metaworld_goals import goal_region, loose, stated_goal
from faea.adapters.metaworld_tasks import CATEGORY_OF, INSTRUCTIONS
from faea.adapters.mujoco_geometry import (
    body_box,
    joint_entry,
    moving_joint,
    nearest_geom,
    part_box,
    robot_contact_forces,
    robot_contacts,
    subtree_bodies,
    subtree_box_at,
)
from faea.adapters.mujoco_render import MujocoCameras, SceneCameras
from faea.adapters.sensing import Contact
from faea.contract.errors import SimulatorError
from faea.contract.rotations import quat_to_matrix, rpy

# These fixed cameras are mounted upside down in MetaWorld's XML: their images are turned 180°.
_INVERTED_CAMERAS = frozenset({"corner", "corner2", "corner3", "corner4"})

# The Sawyer's reach with its hand pointing down is narrower sideways than forward: far from the
# base it reaches (0.1, 0.9, 0.05) and (0, 0.98, 0.28) but not (0.3, 0.85, 0.05) or (0.5, 0.7, 0.05).
# This ellipsoid separates the two (fitted to those measurements); every corner and face centre of
# a task's mocap box, pulled into it, is reached (checked by `conformance.check_reach`).
_REACH_CENTER = (0.0, 0.2, 0.25)
_REACH_RADII = (0.72, 0.775, 0.45)
_REACH_Y = 0.92

# A PD loop from hand error (m) and the hand's motion in the last step (m) to the native action:
# within 2 mm of a target after 21-45 steps, overshooting at most 2.4 mm. Measured with
# MetaWorld's expert targets sent as absolute targets, seeds 0-4: 244/250 solved (the native
# experts: 247/250; a plain gain of 10, as most experts use: 232/250, slow and laggy).
POSITION_GAIN = 25.0
VELOCITY_DAMPING = 50.0
# The Sawyer's fingers close in about 15 control steps (measured on pick-place-v3). Closed, its
# finger-distance reading is about 0.3 with nothing between them and much the same on a thin puck, so
# the action space states no closed-empty reading.
SAWYER_CLOSING_STEPS = 15


def import_metaworld() -> Any:
    # MuJoCo picks its GL backend at import: EGL renders offscreen on Mesa's CPU driver, with no
    # display. A user's explicit MUJOCO_GL wins.
    os.environ.setdefault("MUJOCO_GL", "egl")
    import metaworld

    return metaworld


def _catalogue() -> list[TaskInfo]:
    return [TaskInfo(name, instruction, CATEGORY_OF[name]) for name, instruction in sorted(INSTRUCTIONS.items())]


def _base_position(env: Any) -> tuple[float, float, float]:
    """Where the Sawyer's arm is based (its base link, once the model is forwarded)."""
    import mujoco

    mujoco.mj_forward(env.model, env.data)
    x, y, z = (round(float(v), 3) for v in env.data.body("right_arm_base_link").xpos)
    return x, y, z


def _quaternion_order(env: Any) -> str:
    """The order of the object quaternions in this task's observation.

    Tasks whose ``_get_quat_objects`` goes through scipy's ``Rotation.as_quat()`` report
    ``[x, y, z, w]`` (22 of the 50 in MetaWorld 3.1.1); the others MuJoCo's ``xquat``, ``[w, x, y, z]``.
    """
    source = inspect.getsource(type(env)._get_quat_objects)
    return "xyzw" if "as_quat" in source else "wxyz"


class MetaWorldAdapter(MujocoCameras):
    settles = False  # MetaWorld places its objects at rest
    clean_reset = True  # reset(seed) equals a new simulator's, bit for bit (tests/server/test_pool.py)

    def __init__(self, task: TaskInfo, max_episode_steps: int | None = None) -> None:
        metaworld = import_metaworld()
        self.task = task
        env = metaworld.ALL_V3_ENVIRONMENTS[task.id]()
        if max_episode_steps is not None:  # MetaWorld raises past its own max_path_length
            env.max_path_length = max_episode_steps
        # Privileged, seeded variant: the goal is observable and every reset draws object and goal
        # positions from the env's own generator, which `reset(seed)` re-seeds.
        env._partially_observable = False
        env._freeze_rand_vec = False
        env.seeded_rand_vec = True
        env._set_task_called = True
        env.__dict__.pop("sawyer_observation_space", None)  # cached with the goal hidden
        self._env = env
        self._quat_order = _quaternion_order(env)
        model = env.model
        names = [model.camera(i).name for i in range(model.ncam)]
        # "corner" (the view MetaWorld's own videos use) first: record and replay film the first camera.
        self.cameras = tuple(sorted(names, key=lambda name: name != "corner"))
        self.action_spec = ActionSpec(
            frame="MetaWorld world frame (metres): x to the robot's right, y away from the robot base, z up",
            base_position=_base_position(env),
            position_low=tuple(float(v) for v in env.mocap_low),
            position_high=(float(env.mocap_high[0]), min(float(env.mocap_high[1]), _REACH_Y), float(env.mocap_high[2])),
            reach_center=_REACH_CENTER,
            reach_radii=_REACH_RADII,
            control_hz=round(1.0 / (model.opt.timestep * env.frame_skip), 3),
            max_episode_steps=int(env.max_path_length),
            max_step_m=0.01,
            position_gain=POSITION_GAIN,
            closing_steps=SAWYER_CLOSING_STEPS,
            orientation_note="MetaWorld's Sawyer hand is a position-only mocap, always pointing down",
            notes=(
                "object_rpy is the object's rotation ([roll, pitch, yaw] degrees); gripper_opening is MetaWorld's "
                "finger-distance reading (1 open, 0 closed)"
            ),
        )
        self._cameras = SceneCameras(lambda: (env.model, env.data), turned=_INVERTED_CAMERAS)
        self._robot = set(subtree_bodies(model, model.body("right_arm_base_link").id))
        self._obs = np.zeros(39)
        self._previous = self._obs
        self._success = False
        self._control_hz = self.action_spec.control_hz
        self._joints: dict[str, tuple[str, int]] | None = None
        self.reset(0)

    def reset(self, seed: int) -> None:
        import mujoco

        self._env.seed(seed)
        self._env.reset()
        # MetaWorld's reset moves some fixtures by their model's body positions (a drawer, a plate's
        # cabinet), which the observation it returns does not show yet: read it again once forwarded.
        mujoco.mj_forward(self._env.model, self._env.data)
        self._obs = np.asarray(self._env._get_obs(), dtype=np.float64)
        self._previous = self._obs  # at rest: no motion yet
        self._last_hand = self._obs[:3].copy()
        self._success = False
        if self._joints is None:  # which joint holds which part is the task's model's: found once
            self._joints = self._fixed_joints()

    def apply(self, action: Action) -> StepInfo:
        hand = self._obs[:3]
        moved = hand - self._last_hand
        self._last_hand = hand.copy()
        aim = POSITION_GAIN * (np.asarray(action.position) - hand) - VELOCITY_DAMPING * moved
        delta = np.clip(aim, -1.0, 1.0)
        native = np.array([*delta, np.clip(action.gripper, -1.0, 1.0)], dtype=np.float32)
        obs, reward, _terminated, _truncated, info = self._env.step(native)
        if self._env._did_see_sim_exception:
            raise SimulatorError("MuJoCo reported unstable physics (the simulation diverged)")
        self._previous, self._obs = self._obs, np.asarray(obs, dtype=np.float64)
        self._success = bool(info["success"])
        return StepInfo(success=self._success, native=tuple(native.tolist()), reward=float(reward))

    # --- Restorable: full state and native actions (the dataset export) ---------------------

    def sim_state(self) -> np.ndarray:
        """``[qpos, qvel, mocap_pos, mocap_quat]``: what MetaWorld's physics carries between steps
        (the goal and the object's initial pose are the seed's, set by `reset`)."""
        data = self._env.data
        return np.concatenate([data.qpos, data.qvel, data.mocap_pos.ravel(), data.mocap_quat.ravel()])

    def set_sim_state(self, state: np.ndarray) -> None:
        import mujoco

        env, data = self._env, self._env.data
        state = np.asarray(state, dtype=np.float64)
        sizes = [data.qpos.size, data.qvel.size, data.mocap_pos.size, data.mocap_quat.size]
        if state.size != sum(sizes):
            raise SimulatorError(f"a MetaWorld {self.task.id} state has {sum(sizes)} numbers, got {state.size}")
        qpos, qvel, mocap_pos, mocap_quat = np.split(state, np.cumsum(sizes)[:-1])
        data.qpos[:], data.qvel[:] = qpos, qvel
        data.mocap_pos[:] = mocap_pos.reshape(data.mocap_pos.shape)
        data.mocap_quat[:] = mocap_quat.reshape(data.mocap_quat.shape)
        mujoco.mj_forward(env.model, data)
        self._obs = np.asarray(env._get_obs(), dtype=np.float64)
        self._previous = self._obs
        self._last_hand = self._obs[:3].copy()

    def apply_native(self, native: Any) -> StepInfo:
        action = np.asarray(native, dtype=np.float32).reshape(4)
        self._last_hand = self._obs[:3].copy()
        obs, reward, _terminated, _truncated, info = self._env.step(action)
        if self._env._did_see_sim_exception:
            raise SimulatorError("MuJoCo reported unstable physics (the simulation diverged)")
        self._previous, self._obs = self._obs, np.asarray(obs, dtype=np.float64)
        self._success = bool(info["success"])
        return StepInfo(success=self._success, native=tuple(action.tolist()), reward=float(reward))

    def env_description(self) -> dict[str, Any]:
        return {
            "env_name": self.task.id,
            "env_type": 2,  # robomimic's EnvType.GYM_TYPE
            "env_kwargs": {
                "benchmark": "metaworld",
                "env": f"metaworld.ALL_V3_ENVIRONMENTS[{self.task.id!r}]",
                "partially_observable": False,
                "seeded_rand_vec": True,
                "max_path_length": int(self._env.max_path_length),
            },
            "robot": "sawyer",
        }

    def _points(self) -> dict[str, np.ndarray]:
        """The points the observation reports, by object name (a second object only where there is one)."""
        points = {"object": self._obs[4:7]}
        if self._has_second_object():
            points["object2"] = self._obs[11:14]
        return points

    def _fixed_joints(self) -> dict[str, tuple[str, int]]:
        """``<object>_joint`` -> (the object, the hinge or slide joint that moves the part its point lies on),
        for each reported object a joint holds (a lever, a door's lock, a button, a nail), none for a loose one."""
        model, data = self._env.model, self._env.data
        found = {}
        for name, point in self._points().items():
            if name == "object" and loose(self.task.id):
                continue
            geom = nearest_geom(model, data, point, self._robot)
            joint = None if geom is None else moving_joint(model, int(model.geom_bodyid[geom]))
            if joint is not None:
                found[f"{name}_joint"] = (name, joint)
        return found

    def _has_second_object(self) -> bool:
        return bool(np.any(self._obs[11:18] != 0.0))  # MetaWorld pads a missing second object with zeros

    def _rpy(self, quat: np.ndarray) -> list[float]:
        return rpy(quat_to_matrix(quat, self._quat_order))

    def state(self) -> dict[str, Any]:
        obs = self._obs
        state: dict[str, Any] = {
            "hand_pos": rounded(obs[0:3]),
            "gripper_opening": rounded(obs[3], 3),
            "object_pos": rounded(obs[4:7]),
        }
        if np.any(obs[7:11]):  # 7 tasks report no rotation (all zeros)
            state["object_rpy"] = self._rpy(obs[7:11])
        if self._has_second_object():
            state["object2_pos"] = rounded(obs[11:14])
            if np.any(obs[14:18]):
                state["object2_rpy"] = self._rpy(obs[14:18])
        state["goal_pos"] = rounded(self._env._target_pos)
        qpos, addresses = self._env.data.qpos, self._env.model.jnt_qposadr
        for name, (_, joint) in (self._joints or {}).items():
            state[f"{name}_qpos"] = rounded(qpos[addresses[joint]])
        return state

    def scene(self) -> dict[str, Any]:
        """The object (and a second one) with its box, the goal as a region, the joints that hold a fixed object's
        part (a hinge's axis and anchor: what a lever or a lock turns about), and the task's goal (`metaworld_goals`)."""
        model, data = self._env.model, self._env.data
        # A loose object: its body's box, at the point reported (a nut's handle); a point on a fixture: its part's.
        body = self._object_body() if loose(self.task.id) else None
        objects = {"object": {**self._part_box(self._obs[4:7], self._obs[7:11], body), "graspable": body is not None}}
        if self._has_second_object():
            objects["object2"] = {**self._part_box(self._obs[11:14], self._obs[14:18]), "graspable": False}
        for body in range(model.nbody):  # the wall some tasks put in the way: a fixture the hand must pass over
            if model.body(body).name == "wall":
                objects["wall"] = {**body_box(model, body, data), "pos": rounded(data.xpos[body]),
                                   "rpy": rpy(data.xmat[body].reshape(3, 3))}  # fmt: skip
        geometry: dict[str, Any] = {"objects": objects, "regions": {"goal": goal_region(self.task.id)}}
        points = self._points()
        if self._joints:
            geometry["joints"] = {
                name: joint_entry(model, data, joint, owner, points[owner])
                for name, (owner, joint) in self._joints.items()
            }
        return {"geometry": geometry, "goal": stated_goal(self.task.id)}

    def _part_box(self, point: np.ndarray, quat: np.ndarray, body: int | None = None) -> dict[str, Any]:
        """The box of the part a reported point lies on (or of `body`), in the frame `*_rpy` gives the point."""
        rotation = quat_to_matrix(quat, self._quat_order) if np.any(quat) else np.eye(3)
        if body is not None:
            return subtree_box_at(self._env.model, self._env.data, body, point, rotation)
        return part_box(self._env.model, self._env.data, point, rotation, self._robot)

    def _object_body(self) -> int:
        """The body whose origin is nearest the point the observation reports as the object."""
        return int(np.argmin(np.linalg.norm(self._env.data.xpos - self._obs[4:7], axis=1)))

    def object_speeds(self) -> dict[str, float]:
        """From the last control step's displacement (MetaWorld places its objects at rest)."""
        moved = self._obs - self._previous
        speeds = {"object": float(np.linalg.norm(moved[4:7])) * self._control_hz}
        if self._has_second_object():
            speeds["object2"] = float(np.linalg.norm(moved[11:14])) * self._control_hz
        return speeds

    def contacts(self) -> dict[str, float]:
        return robot_contacts(self._env.model, self._env.data, self._robot)

    def robot_contact_forces(self) -> list[Contact]:
        return robot_contact_forces(self._env.model, self._env.data, self._robot)

    def hand_position(self) -> np.ndarray:
        return self._obs[:3].copy()

    def hand_rotation(self) -> np.ndarray:
        return self._env.data.body("hand").xmat.reshape(3, 3).copy()

    def success(self) -> bool:
        return self._success

    def _close_simulator(self) -> None:
        self._env.close()


class MetaWorldBenchmark:
    name = "metaworld"
    depth_cameras = True  # its adapters render depth and give camera models (vision mode)

    def __init__(self) -> None:
        self._tasks = _catalogue()

    def tasks(self) -> list[TaskInfo]:
        return list(self._tasks)

    def make(self, task_id: str, max_episode_steps: int | None = None) -> Adapter:
        return MetaWorldAdapter(find_task(self._tasks, task_id, self.name), max_episode_steps)
