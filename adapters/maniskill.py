"""ManiSkill3 tabletop tasks (SAPIEN) behind the adapter contract.

The native controller is ``pd_ee_pose``: an absolute TCP pose ``[x, y, z, rx, ry, rz]`` (Euler XYZ)
in the robot *base* frame. We expose absolute positions in the ManiSkill *world* frame instead (the
frame every object pose is reported in), convert them to the base frame here, and hold the
gripper's orientation at its pose from reset (pointing down). The commanded point moves toward the
target at most `MAX_STEP` metres per control step, so the TCP follows a straight line instead of a
joint-space jump that sweeps objects off the table.

SAPIEN needs a Vulkan device even for state-only simulation; on a CPU-only machine that is Mesa's
lavapipe from Mesa 25 (`tools/install-vulkan.sh`). Both the device and the task's asset packs are
checked before the environment is built, so a missing piece is one clear error, never a Vulkan
traceback or ManiSkill's interactive download prompt.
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
from faea.adapters.registry import BenchmarkUnavailableError

# The commanded TCP point moves at most this far per control step (1 m/s at 20 Hz): fast enough
# for ManiSkill's 50-step episodes, slow enough that the IK stays local and the path straight.
MAX_STEP = 0.05

# The workspace in the robot base frame (forward, left, up), in metres; the ManiSkill tabletop
# tasks put their objects around 0.615 m in front of the base, on a table at the base's height.
# Pointing down, the Panda reaches about 0.8 m forward at table height: the far corners are out.
_BASE_WORKSPACE = ((0.30, -0.35, 0.0), (0.80, 0.35, 0.50))

# (task id, what to do, suite). "paper": the FAEA paper's 14 ManiSkill3 tasks.
_TASKS = (
    ("PickCube-v1", "pick up the cube and move it to the goal position", "paper"),
    ("PushCube-v1", "push the cube into the goal region in front of it", "paper"),
    ("PullCube-v1", "pull the cube back into the goal region behind it", "paper"),
    ("LiftPegUpright-v1", "lift the peg lying on the table and stand it upright", "paper"),
    ("StackCube-v1", "pick up cube A and stack it on top of cube B", "paper"),
    ("PokeCube-v1", "grasp the peg and use it to poke the cube into the goal region", "paper"),
    ("RollBall-v1", "push the ball so that it rolls into the goal region", "paper"),
    ("PlaceSphere-v1", "pick up the sphere and place it into the bin", "paper"),
    ("PickSingleYCB-v1", "pick up the object and move it to the goal position", "paper"),
    ("TurnFaucet-v1", "turn the faucet handle to the target angle", "paper"),
    ("StackPyramid-v1", "stack the cubes into a pyramid: cube C on top of cubes A and B", "paper"),
    ("PegInsertionSide-v1", "pick up the peg and insert it sideways into the hole in the box", "paper"),
    ("PlugCharger-v1", "pick up the charger and plug it into the receptacle", "paper"),
    ("AssemblingKits-v1", "pick up the shape and insert it into its slot in the kit", "paper"),
    ("PullCubeTool-v1", "use the L-shaped tool to pull the cube closer to the robot", "extra"),
)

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

_DOWNLOAD = "python -m mani_skill.utils.download_asset {pack}"
_VULKAN_HELP = (
    "ManiSkill (SAPIEN) needs a Vulkan device, even for state-only simulation, and found none usable. "
    "On a machine without a GPU install Mesa >= 25 lavapipe: run `sudo tools/install-vulkan.sh` (Debian 12: "
    "mesa-vulkan-drivers=25.0.7-2~bpo12+1 with libdrm2 and libdrm-amdgpu1 at 2.4.123-1~bpo12+1 from "
    "bookworm-backports; Debian 13: mesa-vulkan-drivers libvulkan1). Debian 12's own Mesa 22 lavapipe is rejected. "
    "Check with `vulkaninfo --summary`."
)


class ManiSkillUnavailableError(BenchmarkUnavailableError):
    """ManiSkill is installed but cannot run this task here (no Vulkan device, missing assets)."""


def _import_maniskill() -> Any:
    # Without a terminal ManiSkill's download prompt raises EOFError, and its skip switch would
    # start a download: missing assets are caught before gym.make (see `_check_assets`).
    import gymnasium as gym
    import mani_skill.envs  # noqa: F401  (registers the environments)

    return gym


def missing_asset_packs(task_id: str) -> list[str]:
    """The ManiSkill asset packs `task_id` needs that are not under MS_ASSET_DIR."""
    from mani_skill.utils.assets import data
    from mani_skill.utils.registration import REGISTERED_ENVS

    missing = []
    for pack in REGISTERED_ENVS[task_id].asset_download_ids:
        sources = data.expand_data_group_into_individual_data_source_ids(pack) if pack in data.DATA_GROUPS else [pack]
        if not all(data.is_data_source_downloaded(source) for source in sources):
            missing.append(pack)
    return missing


def _check_assets(task_id: str) -> None:
    missing = missing_asset_packs(task_id)
    if missing:
        from mani_skill import ASSET_DIR

        commands = " and ".join(f"`{_DOWNLOAD.format(pack=pack)}`" for pack in missing)
        raise ManiSkillUnavailableError(
            f"{task_id} needs the ManiSkill asset pack(s) {', '.join(missing)}, which are not in {ASSET_DIR} "
            f"(<MS_ASSET_DIR>/data; MS_ASSET_DIR defaults to ~/.maniskill). Download with {commands} "
            f"(with the same MS_ASSET_DIR), or choose a task that needs no download."
        )


# SAPIEN compiles its shaders per Vulkan context, and the context lives only while some render
# system does. One kept for the process makes every later env's first frame ~0.1 s instead of
# 4-8 s on lavapipe (a worker that switches task, or a test run over many tasks).
_RENDER_SYSTEMS: dict[str, Any] = {}


def vulkan_device_summary() -> str:
    """SAPIEN's view of the rendering devices; raises `ManiSkillUnavailableError` if none is usable."""
    import sapien

    try:
        summary = sapien.render.get_device_summary()
    except RuntimeError as exc:
        raise ManiSkillUnavailableError(f"{_VULKAN_HELP} (SAPIEN: {exc})") from None
    if "Supported: 1" not in summary:
        raise ManiSkillUnavailableError(f"{_VULKAN_HELP} (SAPIEN sees: {' '.join(summary.split())})")
    return summary


def _keep_render_system(sim_backend: str, render_backend: str) -> None:
    """Open (once per process) a render system on the device ManiSkill will render with."""
    if render_backend in _RENDER_SYSTEMS:
        return
    vulkan_device_summary()
    import sapien
    from mani_skill.envs.utils.system.backend import parse_sim_and_render_backend

    device = parse_sim_and_render_backend(sim_backend, render_backend).render_device
    try:
        _RENDER_SYSTEMS[render_backend] = sapien.render.RenderSystem(device)
    except RuntimeError as exc:
        raise ManiSkillUnavailableError(f"{_VULKAN_HELP} (SAPIEN: {exc})") from None


def _render_backend() -> str:
    # SAPIEN renders on a CUDA device when there is one; otherwise on the CPU (lavapipe).
    chosen = os.environ.get("FAEA_MANISKILL_RENDER_BACKEND")
    if chosen:
        return chosen
    import torch

    return "gpu" if torch.cuda.is_available() else "cpu"


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion [w, x, y, z]."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _numpy(value: Any) -> np.ndarray:
    return np.asarray(value.cpu().numpy() if hasattr(value, "cpu") else value, dtype=np.float64)


class ManiSkillAdapter:
    def __init__(self, task: TaskInfo, env: Any, max_episode_steps: int) -> None:
        self.task = task
        self._env = env
        self._u = env.unwrapped
        self._object_name = _OBJECT_NAMES.get(task.id, "object")
        scene = self._u.scene
        self.cameras = (*scene.human_render_cameras, *scene.sensors)
        self._base_p = np.zeros(3)
        self._base_r = np.eye(3)
        self._hold_euler = np.zeros(3)
        self._command = np.zeros(3)
        self._obs: dict[str, Any] = {}
        self._success = False
        self.reset(0)
        low, high = self._workspace()
        self.action_spec = ActionSpec(
            frame=(
                "ManiSkill world frame (metres), z up, table top at z=0; the robot base stands at "
                f"{rounded(self._base_p, 3)} facing {rounded(self._base_r[:, 0], 3)}"
            ),
            position_low=low,
            position_high=high,
            control_hz=float(self._u.control_freq),
            max_episode_steps=max_episode_steps,
            orientation="fixed: the gripper keeps its orientation from reset (pointing straight down)",
            notes=(
                "the gripper orientation is fixed top-down (held from reset); "
                f"the commanded point moves at most {MAX_STEP} m per control step, in a straight line; "
                "targets the arm cannot reach stop it short (reached: false); gripper_opening is the finger gap "
                "in metres (0.08 fully open); quaternions are [w, x, y, z]; success is ManiSkill's evaluate()"
            ),
        )

    def _workspace(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        # The base-frame box, as a world-frame axis-aligned box (exact for yaws of 90° multiples).
        low, high = (np.asarray(v) for v in _BASE_WORKSPACE)
        corners = np.array([[a, b, c] for a in (low[0], high[0]) for b in (low[1], high[1]) for c in (low[2], high[2])])
        world = corners @ self._base_r.T + self._base_p
        lo, hi = np.round(world.min(axis=0), 3), np.round(world.max(axis=0), 3)
        return (float(lo[0]), float(lo[1]), float(lo[2])), (float(hi[0]), float(hi[1]), float(hi[2]))

    def reset(self, seed: int) -> None:
        from mani_skill.utils.geometry.rotation_conversions import matrix_to_euler_angles, quaternion_to_matrix

        obs, _ = self._env.reset(seed=seed)
        self._obs = obs
        base = _numpy(self._u.agent.robot.pose.raw_pose)[0]
        self._base_p, self._base_r = base[:3], _quat_matrix(base[3:])
        # pd_ee_pose takes Euler XYZ in the base frame; convert the TCP's reset orientation with
        # ManiSkill's own conversions so that holding it is exact.
        arm = self._u.agent.controller.controllers["arm"]
        quat = arm.ee_pose_at_base.q
        self._hold_euler = _numpy(matrix_to_euler_angles(quaternion_to_matrix(quat), "XYZ"))[0]
        self._command = self.hand_position()
        self._success = bool(self._u.evaluate()["success"][0])

    def apply(self, action: Action) -> StepInfo:
        offset = np.asarray(action.position, dtype=np.float64) - self._command
        distance = float(np.linalg.norm(offset))
        if distance > MAX_STEP:
            offset *= MAX_STEP / distance
        previous, self._command = self._command, self._command + offset
        at_base = self._base_r.T @ (self._command - self._base_p)
        # ManiSkill's gripper is +1 open, -1 closed: the opposite of the shared convention.
        native = np.concatenate([at_base, self._hold_euler, [-float(np.clip(action.gripper, -1.0, 1.0))]])
        obs, _reward, _terminated, _truncated, info = self._env.step(native[None].astype(np.float32))
        self._obs = obs
        arm = self._u.agent.controller.controllers["arm"]
        if arm._target_qpos is arm._start_qpos:
            # ManiSkill found no IK solution and holds the arm: keep the command at the last
            # reachable point, so that the next target starts from where the hand is.
            self._command = previous
        if not np.all(np.isfinite(_numpy(obs["agent"]["qpos"]))):
            raise SimulatorError("SAPIEN reported a non-finite robot state (the simulation diverged)")
        self._success = bool(info["success"][0])
        return StepInfo(success=self._success)

    def state(self) -> dict[str, Any]:
        qpos = _numpy(self._obs["agent"]["qpos"])[0]
        state: dict[str, Any] = {"hand_pos": rounded(self.hand_position()), "gripper_opening": rounded(qpos[-2:].sum())}
        for key, value in self._obs.get("extra", {}).items():
            # Relative vectors repeat what the poses say; the TCP pose is hand_pos.
            if "_to_" in key or key == "tcp_pose":
                continue
            name = key.replace("obj_", f"{self._object_name}_", 1) if key.startswith("obj_") else key
            array = _numpy(value)[0]
            if str(getattr(value, "dtype", "")) in ("torch.bool", "bool"):
                state[name] = bool(array.reshape(-1)[0])
            elif name.endswith("_pose") and array.shape == (7,):
                state[name.removesuffix("_pose") + "_pos"] = rounded(array[:3])
                state[name.removesuffix("_pose") + "_quat"] = rounded(array[3:])
            else:
                state[name] = rounded(array.reshape(-1)) if array.size > 1 else rounded(array.reshape(-1)[0])
        return state

    def hand_position(self) -> np.ndarray:
        return _numpy(self._u.agent.tcp.pose.p)[0]

    def success(self) -> bool:
        return self._success

    def render(self, camera: str, width: int, height: int) -> np.ndarray:
        u = self._u
        if camera in u.scene.human_render_cameras:
            # Goal markers are hidden from the agent's sensors but belong in a picture for a reader.
            for obj in u._hidden_objects:
                obj.show_visual()
            u.scene.update_render(update_sensors=False, update_human_render_cameras=True)
            image = u.scene.get_human_render_camera_images(camera)[camera]
            for obj in u._hidden_objects:
                obj.hide_visual()
        elif camera in u.scene.sensors:
            image = u.get_sensor_images()[camera]["rgb"]
        else:
            raise SimulatorError(f"unknown camera {camera!r}; valid cameras: {', '.join(self.cameras)}")
        frame = np.asarray(image.cpu().numpy() if hasattr(image, "cpu") else image)[0, ..., :3]
        # Cameras have a fixed resolution; sample the nearest pixel for the requested size.
        rows = ((np.arange(height) + 0.5) * frame.shape[0] / height).astype(int)
        cols = ((np.arange(width) + 0.5) * frame.shape[1] / width).astype(int)
        return np.ascontiguousarray(frame[rows][:, cols], dtype=np.uint8)

    def close(self) -> None:
        self._env.close()


class ManiSkillBenchmark:
    name = "maniskill"

    def __init__(self) -> None:
        # A static catalogue: listing tasks must not cost ManiSkill's 7-11 s import.
        self._tasks = [TaskInfo(task_id, instruction, suite) for task_id, instruction, suite in _TASKS]

    def tasks(self) -> list[TaskInfo]:
        return list(self._tasks)

    def make(self, task_id: str) -> Adapter:
        task = find_task(self._tasks, task_id, self.name)
        try:
            gym = _import_maniskill()
        except ImportError as exc:
            raise ManiSkillUnavailableError(
                f"ManiSkill cannot be imported ({exc}); install faea[maniskill] (mani-skill==3.0.1, sapien==3.0.3)"
            ) from exc
        from mani_skill.utils.registration import REGISTERED_ENVS

        _check_assets(task_id)
        # One CPU env per session: PhysX on the CPU is deterministic and, for a single env, faster.
        sim_backend = os.environ.get("FAEA_MANISKILL_SIM_BACKEND", "cpu")
        render_backend = _render_backend()
        _keep_render_system(sim_backend, render_backend)
        try:
            env = gym.make(
                task_id,
                num_envs=1,
                obs_mode="state_dict",
                control_mode="pd_ee_pose",
                sim_backend=sim_backend,
                render_backend=render_backend,
                render_mode="rgb_array",
            )
        except RuntimeError as exc:
            if "vk" in str(exc).lower() or "device" in str(exc).lower():
                raise ManiSkillUnavailableError(f"{_VULKAN_HELP} (SAPIEN: {exc})") from None
            raise
        return ManiSkillAdapter(task, env, int(REGISTERED_ENVS[task_id].max_episode_steps))
