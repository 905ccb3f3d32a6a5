"""ManiSkill3 tabletop tasks (SAPIEN) behind the adapter contract.

The native controller is ``pd_ee_pose``: an absolute TCP pose ``[x, y, z, rx, ry, rz]`` in the
robot *base* frame, its rotation as ManiSkill's intrinsic Euler XYZ. We expose absolute positions
and orientations in the ManiSkill *world* frame instead (the frame every object pose is reported
in; orientations as extrinsic XYZ degrees, `faea.contract.rotations`) and convert them here. The
commanded point moves toward the target at most `MAX_STEP` metres per control step and the
commanded rotation at most `MAX_TURN_DEG`, so the TCP follows a straight line instead of a
joint-space jump that sweeps objects off the table. Without a commanded orientation the TCP holds
the last one (from reset: pointing down).

SAPIEN needs a Vulkan device even for state-only simulation; on a CPU-only machine that is Mesa's
lavapipe from Mesa 25 (`tools/install-vulkan.sh`). Both the device and the task's asset packs are
checked before the environment is built, so a missing piece is one clear error, never a Vulkan
traceback or ManiSkill's interactive download prompt.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.adapters import maniskill_sensing
from faea.adapters.base import (
    Action,
    ActionSpec,
    Adapter,
    StepInfo,
    TaskInfo,
    find_task,
    rounded,
)
from faea.adapters.maniskill_setup import (  # noqa: F401  (re-exported: this adapter's error and checks)
    TASKS,
    ManiSkillUnavailableError,
    make_env,
    missing_asset_packs,
    needs,
    vulkan_device_summary,
)
from faea.adapters.sensing import CameraModel, Contact
from faea.contract.errors import SimulatorError
from faea.contract.rotations import quat_to_matrix, rpy, rpy_to_matrix, step_toward

# The commanded TCP point moves at most this far per control step (1 m/s at 20 Hz): fast enough
# for ManiSkill's 50-step episodes, slow enough that the IK stays local and the path straight.
MAX_STEP = 0.05
# ... and the commanded rotation at most this many degrees: a 45° yaw is within 3° after 8 control
# steps with the TCP drifting 0.5 mm (a sudden 45° command: 6 steps, but joint jumps of 0.3 rad).
MAX_TURN_DEG = 10.0
# Pointing down, the wrist yaws from about -130° to +230° of the reset yaw (its joint's range);
# tilts beyond about 45° have no IK solution and stall.
YAW_RANGE = (-130.0, 230.0)
MAX_TILT = 45.0

# The workspace in the robot base frame (forward, left, up), in metres: this box, cut by a sphere
# of radius _REACH_RADIUS around base + _REACH_CENTER. Pointing straight down, every corner, face
# and edge centre of it, and 40 random boundary points, are reached within 0.1 mm (PickCube,
# StackCube, and RollBall's turned base; seeds 0-4). The TCP cannot go lower than 1 cm: the
# fingertips are 9.5 mm below it.
_BASE_WORKSPACE = ((0.30, -0.45, 0.01), (0.85, 0.45, 0.60))
_REACH_CENTER = (-0.04, 0.0, 0.08)
_REACH_RADIUS = 0.83

# ManiSkill calls a task's main object "obj"; the state names it for what it is.
_OBJECT_NAMES = {
    "PickCube-v1": "cube",
    "PushCube-v1": "cube",
    "PullCube-v1": "cube",
    "LiftPegUpright-v1": "peg",
    "PlaceSphere-v1": "sphere",
    "PickSingleYCB-v1": "object",
    "AssemblingKits-v1": "object",
}


def _numpy(value: Any) -> np.ndarray:
    return np.asarray(value.cpu().numpy() if hasattr(value, "cpu") else value, dtype=np.float64)


class ManiSkillAdapter:
    settles = True  # some scenes start with objects resting on others (StackPyramid) or rolling
    clean_reset = True  # reset(seed) equals a new simulator's, bit for bit (tests/server/test_pool.py)

    def __init__(self, task: TaskInfo, env: Any, max_episode_steps: int) -> None:
        self.task = task
        self._env = env
        self._sim = env.unwrapped
        self._object_name = _OBJECT_NAMES.get(task.id, "object")
        scene = self._sim.scene
        self.cameras = (*scene.human_render_cameras, *scene.sensors)
        self._base_p = np.zeros(3)
        self._base_r = np.eye(3)
        self._rotation = np.eye(3)  # the commanded TCP rotation (world), slewing toward _goal_rotation
        self._goal_rotation = np.eye(3)
        self._command = np.zeros(3)
        self._obs: dict[str, Any] = {}
        self._gripper_command = 1.0  # the last native gripper command (+1 open)
        self._positions: dict[str, np.ndarray] = {}
        self._speeds: dict[str, float] = {}
        self._success = False
        self.reset(0)
        low, high = self._workspace()
        self.action_spec = ActionSpec(
            frame="ManiSkill world frame (metres), z up, table top at z=0",
            base_position=tuple(rounded(self._base_p)),
            base_facing=tuple(rounded(self._base_r[:, 0])),
            position_low=low,
            position_high=high,
            reach_center=self._reach_center(),
            reach_radii=(_REACH_RADIUS,) * 3,
            control_hz=float(self._sim.control_freq),
            max_episode_steps=max_episode_steps,
            max_step_m=MAX_STEP,
            orientation_control=True,
            yaw_range_deg=YAW_RANGE,
            max_tilt_deg=MAX_TILT,
            max_turn_deg_per_step=MAX_TURN_DEG,
            closing_axis=(0.0, 1.0, 0.0),
            gripper_closed_empty=0.0,  # the finger gap closed on nothing (measured)
            notes=(
                "the commanded point moves in a straight line; targets the arm cannot reach stop it short (stalled); "
                "gripper_opening is the finger gap in metres (0.08 fully open); success is ManiSkill's evaluate()"
            ),
        )

    def _workspace(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        # The base-frame box, as a world-frame axis-aligned box (exact for yaws of 90° multiples).
        low, high = (np.asarray(v) for v in _BASE_WORKSPACE)
        corners = np.array([[a, b, c] for a in (low[0], high[0]) for b in (low[1], high[1]) for c in (low[2], high[2])])
        world = corners @ self._base_r.T + self._base_p
        lo, hi = np.round(world.min(axis=0), 3), np.round(world.max(axis=0), 3)
        return (float(lo[0]), float(lo[1]), float(lo[2])), (float(hi[0]), float(hi[1]), float(hi[2]))

    def _reach_center(self) -> tuple[float, float, float]:
        center = self._base_r @ np.asarray(_REACH_CENTER) + self._base_p
        return (round(float(center[0]), 3), round(float(center[1]), 3), round(float(center[2]), 3))

    def reset(self, seed: int) -> None:
        # Rebuilt, not reset in place: a PhysX scene keeps solver state (contact caches) across a reset,
        # so a try after another try of the same scene parts from a new simulator's at its first
        # contacts, and its success need not replay (tests/server/test_pool.py). A rebuild costs about
        # what an in-place reset does here (0.3 s).
        obs, _ = self._env.reset(seed=seed, options={"reconfigure": True})
        self._obs = obs
        base = _numpy(self._sim.agent.robot.pose.raw_pose)[0]
        self._base_p, self._base_r = base[:3], quat_to_matrix(base[3:])
        # Hold exactly pointing down at the reset yaw: the reset pose is tilted up to 3° by joint
        # noise, and with that tilt the IK fails near the edge of the workspace (10 cm short).
        yaw = float(np.degrees(np.arctan2(*self.hand_rotation()[[1, 0], 0])))
        self._rotation = rpy_to_matrix([180.0, 0.0, yaw])
        self._goal_rotation = self._rotation.copy()
        self._command = self.hand_position()
        self._positions = self._object_positions()
        self._speeds = dict.fromkeys(self._positions, 0.0)
        self._success = bool(self._sim.evaluate()["success"][0])

    def _euler_at_base(self, rotation: np.ndarray) -> np.ndarray:
        """A world-frame TCP rotation as pd_ee_pose's base-frame Euler angles (ManiSkill's own conversion)."""
        import torch
        from mani_skill.utils.geometry.rotation_conversions import matrix_to_euler_angles

        at_base = torch.as_tensor(self._base_r.T @ rotation, dtype=torch.float64)
        return _numpy(matrix_to_euler_angles(at_base, "XYZ"))

    def apply(self, action: Action) -> StepInfo:
        offset = np.asarray(action.position, dtype=np.float64) - self._command
        distance = float(np.linalg.norm(offset))
        if distance > MAX_STEP:
            offset *= MAX_STEP / distance
        previous, self._command = self._command, self._command + offset
        if action.orientation is not None:
            self._goal_rotation = rpy_to_matrix(action.orientation)
        turned, self._rotation = self._rotation, step_toward(self._rotation, self._goal_rotation, MAX_TURN_DEG)
        at_base = self._base_r.T @ (self._command - self._base_p)
        # ManiSkill's gripper is +1 open, -1 closed: the opposite of the shared convention.
        gripper = -float(np.clip(action.gripper, -1.0, 1.0))
        self._gripper_command = gripper
        native = np.concatenate([at_base, self._euler_at_base(self._rotation), [gripper]])
        obs, reward, _terminated, _truncated, info = self._env.step(native[None].astype(np.float32))
        self._obs = obs
        arm = self._sim.agent.controller.controllers["arm"]
        if arm._target_qpos is arm._start_qpos:
            # ManiSkill found no IK solution and holds the arm: keep the command at the last
            # reachable pose, so that the next target starts from where the hand is.
            self._command, self._rotation = previous, turned
        if not np.all(np.isfinite(_numpy(obs["agent"]["qpos"]))):
            raise SimulatorError("SAPIEN reported a non-finite robot state (the simulation diverged)")
        positions = self._object_positions()
        hz = float(self._sim.control_freq)
        self._speeds = {
            name: float(np.linalg.norm(p - self._positions.get(name, p))) * hz for name, p in positions.items()
        }
        self._positions = positions
        self._success = bool(info["success"][0])
        return StepInfo(
            success=self._success, native=tuple(native.tolist()), reward=float(_numpy(reward).reshape(-1)[0])
        )

    # --- Restorable: full state and native actions (the dataset export) ---------------------

    def sim_state(self) -> dict[str, Any]:
        """ManiSkill's `get_state_dict()` (actors and articulations), as numpy, batch dimension dropped."""

        def plain(value: Any) -> Any:
            return {k: plain(v) for k, v in value.items()} if isinstance(value, dict) else _numpy(value)[0]

        return plain(self._sim.get_state_dict())

    def set_sim_state(self, state: Any) -> None:
        import torch

        def batched(value: Any) -> Any:
            if isinstance(value, dict):
                return {k: batched(v) for k, v in value.items()}
            return torch.as_tensor(np.asarray(value, dtype=np.float32))[None]

        self._sim.set_state_dict(batched(state))
        self._obs = self._sim.get_obs()
        self._command = self.hand_position()
        self._positions = self._object_positions()
        self._speeds = dict.fromkeys(self._positions, 0.0)
        self._success = bool(self._sim.evaluate()["success"][0])

    def apply_native(self, native: Any) -> StepInfo:
        action = np.asarray(native, dtype=np.float32).reshape(1, -1)
        self._gripper_command = float(action[0, -1])
        obs, reward, _terminated, _truncated, info = self._env.step(action)
        self._obs = obs
        self._positions = self._object_positions()
        self._success = bool(info["success"][0])
        return StepInfo(self._success, tuple(float(v) for v in action[0]), float(_numpy(reward).reshape(-1)[0]))

    def joint_action(self) -> tuple[float, ...]:
        """The last step as a ``pd_joint_pos`` action: the arm's joint drive targets (rad) that
        pd_ee_pose's IK set, and the same gripper command. The two controllers share their drive
        gains, so it is the same step; ManiSkill converts control modes from this one."""
        arm = self._sim.agent.controller.controllers["arm"]
        return (*(float(v) for v in _numpy(arm._target_qpos)[0]), self._gripper_command)

    def env_description(self) -> dict[str, Any]:
        sim = self._sim
        return {
            "env_name": self.task.id,
            "env_type": 3,
            "env_kwargs": {
                "obs_mode": "none",
                "control_mode": "pd_ee_pose",
                "sim_backend": sim.backend.sim_backend,
                "render_mode": "rgb_array",
                "num_envs": 1,
            },
            "max_episode_steps": self.action_spec.max_episode_steps,
            "control_freq": float(sim.control_freq),
            "robot": str(sim.agent.uid),
        }

    def _poses(self) -> dict[str, np.ndarray]:
        """The poses (7: position, quaternion wxyz) the observation reports, by the state's names."""
        poses = {}
        for key, value in self._obs.get("extra", {}).items():
            if "_to_" in key or key == "tcp_pose" or not key.endswith("_pose"):
                continue
            array = _numpy(value)[0]
            if array.shape == (7,):
                name = key.replace("obj_", f"{self._object_name}_", 1) if key.startswith("obj_") else key
                poses[name.removesuffix("_pose")] = array
        return poses

    def _object_positions(self) -> dict[str, np.ndarray]:
        return {name: pose[:3] for name, pose in self._poses().items() if name != "goal"}

    def state(self) -> dict[str, Any]:
        qpos = _numpy(self._obs["agent"]["qpos"])[0]
        state: dict[str, Any] = {
            "hand_pos": rounded(self.hand_position()),
            "hand_rpy": rpy(self.hand_rotation()),
            "gripper_opening": rounded(qpos[-2:].sum()),
        }
        poses = self._poses()
        for key, value in self._obs.get("extra", {}).items():
            # Relative vectors repeat what the poses say; the TCP pose is hand_pos.
            if "_to_" in key or key == "tcp_pose":
                continue
            name = key.replace("obj_", f"{self._object_name}_", 1) if key.startswith("obj_") else key
            array = _numpy(value)[0]
            if name.removesuffix("_pose") in poses and name.endswith("_pose"):
                pose = poses[name.removesuffix("_pose")]
                state[name.removesuffix("_pose") + "_pos"] = rounded(pose[:3])
                state[name.removesuffix("_pose") + "_rpy"] = rpy(quat_to_matrix(pose[3:]))
            elif str(getattr(value, "dtype", "")) in ("torch.bool", "bool"):
                state[name] = bool(array.reshape(-1)[0])
            else:
                state[name] = rounded(array.reshape(-1)) if array.size > 1 else rounded(array.reshape(-1)[0])
        if self.task.id == "PokeCube-v1":  # its own goal_pos observation holds the peg's position
            state["goal_pos"] = rounded(_numpy(self._sim.goal_region.pose.p)[0])
        return state

    def scene(self) -> dict[str, Any]:
        from faea.adapters.maniskill_tasks import task_scene

        return task_scene(self.task.id, self._sim, self._object_name, self.state(), self.action_spec)

    def object_speeds(self) -> dict[str, float]:
        return dict(self._speeds)

    def contacts(self) -> dict[str, float]:
        """Actors touching the robot's links, with the normal force (N: contact impulse / time step)."""
        robot = {link.name for link in self._sim.agent.robot.get_links()}
        dt = float(self._sim.scene.timestep)
        forces: dict[str, float] = {}
        for contact in self._sim.scene.get_contacts():
            names = [body.entity.name for body in contact.bodies]
            if (names[0] in robot) == (names[1] in robot):
                continue
            other = names[1] if names[0] in robot else names[0]
            impulse = sum(float(np.linalg.norm(point.impulse)) for point in contact.points)
            forces[other] = forces.get(other, 0.0) + impulse / dt
        return forces

    def robot_contact_forces(self) -> list[Contact]:
        return maniskill_sensing.robot_contact_forces(self._sim)

    def hand_position(self) -> np.ndarray:
        return _numpy(self._sim.agent.tcp.pose.p)[0]

    def hand_rotation(self) -> np.ndarray:
        return quat_to_matrix(_numpy(self._sim.agent.tcp.pose.q)[0])

    def success(self) -> bool:
        return self._success

    def render(self, camera: str, width: int, height: int, quality: str = "interactive") -> np.ndarray:
        """ManiSkill's own cameras, as its renderer draws them (at any `quality`: there is only its own)."""
        sim = self._sim
        if camera in sim.scene.human_render_cameras:
            # Goal markers are hidden from the agent's sensors but belong in a picture for a reader.
            for obj in sim._hidden_objects:
                obj.show_visual()
            sim.scene.update_render(update_sensors=False, update_human_render_cameras=True)
            image = sim.scene.get_human_render_camera_images(camera)[camera]
            for obj in sim._hidden_objects:
                obj.hide_visual()
        elif camera in sim.scene.sensors:
            image = sim.get_sensor_images()[camera]["rgb"]
        else:
            raise SimulatorError(f"unknown camera {camera!r}; valid cameras: {', '.join(self.cameras)}")
        frame = np.asarray(image.cpu().numpy() if hasattr(image, "cpu") else image)[0, ..., :3]
        # Cameras have a fixed resolution; sample the nearest pixel for the requested size.
        rows, cols = maniskill_sensing.sample(frame.shape[0], height), maniskill_sensing.sample(frame.shape[1], width)
        return np.ascontiguousarray(frame[rows][:, cols], dtype=np.uint8)

    def render_depth(self, camera: str, width: int, height: int) -> np.ndarray:
        return maniskill_sensing.render_depth(self._sim, camera, width, height)

    def camera_model(self, camera: str, width: int, height: int) -> CameraModel:
        return maniskill_sensing.camera_model(self._sim, camera, width, height)

    def close(self) -> None:
        self._env.close()


class ManiSkillBenchmark:
    name = "maniskill"
    depth_cameras = True  # its adapters render depth and give camera models (vision mode)

    def __init__(self) -> None:
        # A static catalogue: listing tasks must not cost ManiSkill's 7-11 s import.
        self._tasks = [
            TaskInfo(task_id, instruction, suite, needs=needs(task_id)) for task_id, instruction, suite in TASKS
        ]

    def tasks(self) -> list[TaskInfo]:
        return list(self._tasks)

    def make(self, task_id: str, max_episode_steps: int | None = None) -> Adapter:
        task = find_task(self._tasks, task_id, self.name)
        env, limit = make_env(task_id, max_episode_steps)
        return ManiSkillAdapter(task, env, limit)
