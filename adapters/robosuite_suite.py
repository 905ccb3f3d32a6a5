"""robosuite 1.4's own single-arm tasks with the Panda, and the OSC conversion LIBERO shares.

robosuite (and LIBERO, which is built on it) drives the arm with its OSC_POSE controller: the
native action is a *delta* pose in [-1, 1]^6, scaled to at most 5 cm and 0.5 rad per control step,
plus one gripper command. `OscArm` turns the shared absolute target into that delta from the
measured hand pose at every control step (native = (target - hand) / scale, shortened along the
line when it exceeds one step), with an outer PD loop (see POSITION_GAIN), so the hand settles on
the target without steady-state offset. The gripper's
orientation is held at the pose it had after reset (pointing down).

This module is named ``robosuite_suite`` so that it never shadows the ``robosuite`` package.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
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

# robosuite's Panda gripper moves its finger command by 0.01 per physics substep (0.25 per control
# step at 20 Hz) in the direction of the sign of its action. We track a commanded level with it:
# move while the level is more than half a control step's travel away from the command.
_GRIPPER_DEADBAND = 0.125
QUAT_DECIMALS = 3
# Outer loop (per control step): aim = gain * (target - hand) - damping * (hand motion in the last
# step). Measured on Lift and libero_object: within 3 mm of an unobstructed target 5-15 cm away in
# 11-25 control steps, settling to 0.2 mm, with no overshoot beyond 3 mm.
POSITION_GAIN = 2.0
VELOCITY_DAMPING = 1.5  # 0.001 of a unit quaternion is about 0.1 degree


def import_robosuite() -> Any:
    """Import robosuite quietly: EGL for offscreen rendering, and no macro-file warnings."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    # robosuite logs (and LIBERO prints) set-up chatter; none of it may reach a stdio MCP channel.
    with contextlib.redirect_stdout(sys.stderr):
        import robosuite
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    return robosuite


def quat_wxyz(matrix: np.ndarray) -> np.ndarray:
    """The unit quaternion [w, x, y, z] of a rotation matrix, with w >= 0."""
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(matrix, dtype=np.float64).reshape(9))
    return quat if quat[0] >= 0 else -quat


class OscArm:
    """The shared action abstraction on top of a robosuite single-arm env with OSC_POSE."""

    def __init__(self, env: Any) -> None:
        import mujoco

        self._mujoco = mujoco
        self.env = env
        robot = env.robots[0]
        controller = robot.controller
        if not (getattr(controller, "use_delta", False) and getattr(controller, "use_ori", False)):
            raise SimulatorError(f"expected robosuite's delta OSC_POSE controller, got {type(controller).__name__}")
        self.robot = robot
        scale = np.asarray(controller.output_max, dtype=np.float64) / np.asarray(controller.input_max, dtype=np.float64)
        self.position_scale = scale[:3]  # metres per unit of native action
        self.rotation_scale = scale[3:6]  # radians per unit of native action
        self.has_gripper = robot.gripper.dof > 0
        model = env.sim.model._model
        self._site = robot.eef_site_id
        self._finger_qpos = [
            int(model.jnt_qposadr[model.joint(name).id]) for name in robot.gripper.joints if model.joint(name).id >= 0
        ]
        self._hold = np.eye(3)
        self._last_hand: np.ndarray | None = None
        self._frames = FrameRenderer(model)

    @property
    def model(self) -> Any:
        return self.env.sim.model._model

    @property
    def data(self) -> Any:
        return self.env.sim.data._data

    def after_reset(self) -> None:
        """Forget the gripper level of the previous try and hold the orientation the hand has now."""
        if self.has_gripper:
            self.robot.gripper.current_action = np.zeros(self.robot.gripper.dof)
        # The solver's warm start is not part of the state an init state sets; left over from the
        # previous try it perturbs the next one by 1e-13, enough to break bit-exact replays.
        self.data.qacc_warmstart[:] = 0.0
        self._hold = self.data.site_xmat[self._site].reshape(3, 3).copy()
        self._last_hand = None

    def hand_position(self) -> np.ndarray:
        return self.data.site_xpos[self._site].copy()

    def hand_quat(self) -> np.ndarray:
        return quat_wxyz(self.data.site_xmat[self._site])

    def gripper_opening(self) -> float:
        """Distance between the fingers in metres (Panda: about 0.08 open, 0 closed)."""
        qpos = self.data.qpos
        return float(sum(abs(qpos[a]) for a in self._finger_qpos))

    def native(self, action: Action) -> np.ndarray:
        hand = self.hand_position()
        moved = hand - (self._last_hand if self._last_hand is not None else hand)
        self._last_hand = hand
        # An outer PD loop on the measured hand: robosuite's OSC alone reaches a goal placed on
        # the target but overshoots by up to a centimetre when it arrives at speed (measured).
        aim = POSITION_GAIN * (np.asarray(action.position, dtype=np.float64) - hand) - VELOCITY_DAMPING * moved
        delta = aim / self.position_scale
        delta /= max(1.0, float(np.max(np.abs(delta))))  # keep the straight line when capped
        error = np.zeros(4)
        current = self.data.site_xmat[self._site].reshape(3, 3)
        self._mujoco.mju_mat2Quat(error, (self._hold @ current.T).reshape(9))
        rotvec = np.zeros(3)
        self._mujoco.mju_quat2Vel(rotvec, error, 1.0)
        turn = rotvec / self.rotation_scale
        turn /= max(1.0, float(np.max(np.abs(turn))))
        native = [*delta, *turn]
        if self.has_gripper:
            # The Panda gripper's own state is a finger command in [-1, 1] (-1 open, +1 closed, as
            # ours); its action only says which way to move it. Move toward the commanded level.
            level = float(np.asarray(self.robot.gripper.current_action).reshape(-1)[-1])
            gap = float(np.clip(action.gripper, -1.0, 1.0)) - level
            native.append(0.0 if abs(gap) <= _GRIPPER_DEADBAND else float(np.sign(gap)))
        return np.asarray(native, dtype=np.float64)

    def render(self, camera: str, width: int, height: int) -> np.ndarray:
        return self._frames.render(self.data, camera, width, height)

    def cameras(self, first: tuple[str, ...] = ("agentview",)) -> tuple[str, ...]:
        model = self.model
        names = [model.camera(i).name for i in range(model.ncam)]
        return tuple([n for n in first if n in names] + [n for n in names if n not in first])

    def close(self) -> None:
        self._frames.close()


def check_finite(env: Any) -> None:
    if not (np.all(np.isfinite(env.sim.data.qpos)) and np.all(np.isfinite(env.sim.data.qvel))):
        raise SimulatorError("MuJoCo reported unstable physics (the simulation diverged)")


# --- robosuite's own tasks -----------------------------------------------------------------------

# name: (instruction, per-try step limit)
TASKS: dict[str, tuple[str, int]] = {
    "Lift": ("lift the cube off the table (success: more than 4 cm above the table)", 500),
    "Stack": ("pick up the red cube (cubeA) and stack it on the green cube (cubeB)", 500),
    "PickPlace": ("put the milk, bread, cereal and can each into its own compartment of the right bin", 1000),
    "PickPlaceMilk": ("put the milk carton into its compartment of the right bin", 500),
    "PickPlaceBread": ("put the bread into its compartment of the right bin", 500),
    "PickPlaceCereal": ("put the cereal box into its compartment of the right bin", 500),
    "PickPlaceCan": ("put the can into its compartment of the right bin", 500),
    "NutAssembly": ("fit the square nut onto the square peg and the round nut onto the round peg", 1000),
    "NutAssemblySquare": ("fit the square nut onto the square peg", 500),
    "NutAssemblyRound": ("fit the round nut onto the round peg", 500),
    "Door": ("open the door: turn the handle down, then pull the door open", 500),
    "Wipe": ("wipe all the markings off the table with the wiping tool", 1000),
}


class RobosuiteAdapter:
    def __init__(self, task: TaskInfo) -> None:
        robosuite = import_robosuite()
        self.task = task
        with contextlib.redirect_stdout(sys.stderr):
            self._env = robosuite.make(
                task.id,
                robots="Panda",
                controller_configs=robosuite.load_controller_config(default_controller="OSC_POSE"),
                has_renderer=False,
                has_offscreen_renderer=False,  # rendered on demand with our own renderer
                use_camera_obs=False,
                hard_reset=False,  # reuse the simulator across resets (no rebuild from XML)
                ignore_done=True,  # the server enforces the per-try limit
                horizon=10**6,
            )
        self._arm = OscArm(self._env)
        self.cameras = self._arm.cameras()
        self._obs: dict[str, Any] = {}
        self.reset(0)
        if task.id.startswith("PickPlace"):  # two bins side by side instead of a table
            table = (np.asarray(self._env.bin1_pos) + np.asarray(self._env.bin2_pos)) / 2
        else:
            table = np.asarray(self._env.table_offset, dtype=np.float64)
        hand = self._arm.hand_position()
        gripper = "" if self._arm.has_gripper else "; this task mounts a wiping tool: gripper is ignored"
        self.action_spec = ActionSpec(
            frame=(
                "robosuite world frame (metres): x away from the robot base, y to the robot's left, z up; "
                f"robot base at {rounded(self._arm.robot.base_pos, 3)}, table top centre at {rounded(table, 3)}"
            ),
            position_low=(float(table[0] - 0.35), float(table[1] - 0.45), float(table[2] - 0.02)),
            position_high=(float(table[0] + 0.35), float(table[1] + 0.45), float(max(hand[2], table[2]) + 0.35)),
            control_hz=float(self._env.control_freq),
            max_episode_steps=TASKS[task.id][1],
            orientation="held fixed at the orientation after reset (gripper pointing down)",
            notes=(
                "robosuite OSC_POSE: the hand moves at most 5 cm per control step; quaternions are [w, x, y, z]; "
                f"gripper_opening is the finger gap in metres (about 0.08 open); the fingers take about "
                f"8 control steps from open to closed{gripper}"
            ),
        )

    def reset(self, seed: int) -> None:
        # robosuite draws object placements and joint noise from NumPy's global generator; this
        # process runs one simulator, so seeding it makes `reset(seed)` reproducible.
        np.random.seed(seed)
        self._obs = self._env.reset()
        self._arm.after_reset()

    def apply(self, action: Action) -> StepInfo:
        self._obs, _reward, _done, _info = self._env.step(self._arm.native(action))
        check_finite(self._env)
        return StepInfo(success=self.success())

    def state(self) -> dict[str, Any]:
        state: dict[str, Any] = {
            "hand_pos": rounded(self._arm.hand_position()),
            "hand_quat": rounded(self._arm.hand_quat(), QUAT_DECIMALS),
        }
        if self._arm.has_gripper:
            state["gripper_opening"] = rounded(self._arm.gripper_opening())
        for name, value in self._obs.items():
            # robosuite's object observables, minus the hand-relative duplicates and concatenations
            if name.startswith(("robot0_", "gripper_", "object-state")) or "_to_" in name:
                continue
            value = np.asarray(value, dtype=np.float64).reshape(-1)
            if name.endswith("quat") and value.size == 4:
                value = value[[3, 0, 1, 2]]  # robosuite's [x, y, z, w] to our [w, x, y, z]
                value = value if value[0] >= 0 else -value
                state[name] = rounded(value, QUAT_DECIMALS)
            else:
                state[name] = rounded(value) if value.size > 1 else rounded(value[0])
        state.update(self._goals())
        return state

    def _goals(self) -> dict[str, Any]:
        """Where things must go, when the task has a place (bins, pegs) rather than a relation."""
        env = self._env
        goals: dict[str, Any] = {}
        if self.task.id.startswith("PickPlace"):
            for i, obj in enumerate(env.objects):
                if not env.single_object_mode or i == env.object_id:
                    goals[f"{obj.name}_goal_pos"] = rounded(env.target_bin_placements[i])
        elif self.task.id.startswith("NutAssembly"):
            for peg, nut, index in (("peg1", "SquareNut", 0), ("peg2", "RoundNut", 1)):
                if not env.single_object_mode or env.nut_id == index:
                    goals[f"{nut}_goal_pos"] = rounded(env.sim.data.body_xpos[env.sim.model.body_name2id(peg)])
        return goals

    def hand_position(self) -> np.ndarray:
        return self._arm.hand_position()

    def success(self) -> bool:
        return bool(self._env._check_success())

    def render(self, camera: str, width: int, height: int) -> np.ndarray:
        return self._arm.render(camera, width, height)

    def close(self) -> None:
        self._arm.close()
        self._env.close()


class RobosuiteBenchmark:
    name = "robosuite"

    def __init__(self) -> None:
        self._tasks = [TaskInfo(name, instruction, "robosuite") for name, (instruction, _) in TASKS.items()]

    def tasks(self) -> list[TaskInfo]:
        return list(self._tasks)

    def make(self, task_id: str) -> Adapter:
        return RobosuiteAdapter(find_task(self._tasks, task_id, self.name))
