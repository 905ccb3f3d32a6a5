"""The shared action on robosuite's OSC_POSE controller, for robosuite's own tasks and LIBERO.

robosuite (and LIBERO, which is built on it) drives the arm with its OSC_POSE controller: the
native action is a *delta* pose in [-1, 1]^6, scaled to at most 5 cm and 0.5 rad per control step,
plus one gripper command. `OscArm` turns the shared absolute target into that delta from the
measured hand pose at every control step: an outer PD loop on position (see POSITION_GAIN), so
the hand settles on the target without steady-state offset, and a P loop on orientation toward
the commanded (or held) hand rotation, capped per step so that a large turn does not fling the
hand off its position.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import types
from typing import Any

import numpy as np

from faea.adapters.base import Action
from faea.adapters.mujoco_render import SceneCameras
from faea.adapters.sensing import Contact
from faea.contract.errors import SimulatorError
from faea.contract.rotations import rotation_vector, rpy_to_matrix

# robosuite's renderer (and so LIBERO's) hides geom group 0: the collision meshes.
ROBOSUITE_HIDDEN_GROUPS = (0,)

# robosuite's Panda gripper moves its finger command by 0.01 per physics substep (0.25 per control
# step at 20 Hz) in the direction of the sign of its action. We track a commanded level with it:
# move while the level is more than half a control step's travel away from the command.
_GRIPPER_DEADBAND = 0.125
# Outer loop (per control step): aim = gain * (target - hand) - damping * (hand motion in the last
# step). Measured on Lift and libero_object: within 3 mm of an unobstructed target 5-15 cm away in
# 11-25 control steps, settling to 0.2 mm, with no overshoot beyond 3 mm.
POSITION_GAIN = 2.0
VELOCITY_DAMPING = 1.5
# Orientation: turn = gain * rotation error, at most TURN_CAP native units (x 0.5 rad) a step.
# Measured on Lift: a 45° yaw is within 3° after 19 control steps, with the hand drifting at
# most 7 mm meanwhile (gain 1 and no cap: 16 steps, 29 mm of drift).
ROTATION_GAIN = 2.0
TURN_CAP = 0.4


def import_robosuite() -> Any:
    """Import robosuite quietly: EGL for offscreen rendering, and no macro-file warnings."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    # robosuite warns three lines at every import when it finds no private macro file; its defaults
    # are what we run on purpose, so an empty one stands in.
    sys.modules.setdefault("robosuite.macros_private", types.ModuleType("robosuite.macros_private"))
    # robosuite logs (and LIBERO prints) set-up chatter; none of it may reach a stdio MCP channel.
    with contextlib.redirect_stdout(sys.stderr):
        import robosuite
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    return robosuite


class OscArm:
    """The shared action abstraction on top of a robosuite single-arm env with OSC_POSE."""

    def __init__(self, env: Any) -> None:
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
        self._hold = np.eye(3)  # the commanded hand rotation: held until another is commanded
        from faea.adapters.mujoco_geometry import subtree_bodies

        self.robot_bodies = set(subtree_bodies(model, int(model.body(robot.robot_model.root_body).id)))
        self._last_hand: np.ndarray | None = None
        self.views = SceneCameras(lambda: (self.model, self.data), ROBOSUITE_HIDDEN_GROUPS)  # the adapters' `_cameras`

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

    def sim_state(self) -> np.ndarray:
        """robosuite's flattened MuJoCo state, ``[time, qpos, qvel]`` (robomimic's ``states``)."""
        return np.asarray(self.env.sim.get_state().flatten(), dtype=np.float64)

    def proprioception(self) -> dict[str, np.ndarray]:
        """The robot as robosuite's own observables report it (their names, frames and conventions:
        ``robot0_eef_pos`` the grip site, ``robot0_eef_quat`` the hand body's [x, y, z, w], the finger
        and arm joint positions, the arm joint velocities). What LIBERO's and robomimic's datasets store."""
        data, robot = self.data, self.robot
        quat = np.asarray(data.body(robot.robot_model.eef_name).xquat, dtype=np.float64)  # [w, x, y, z]
        reading = {
            "robot0_eef_pos": np.array(data.site_xpos[robot.eef_site_id], dtype=np.float64),
            "robot0_eef_quat": quat[[1, 2, 3, 0]],
            "robot0_joint_pos": np.array(data.qpos[robot._ref_joint_pos_indexes], dtype=np.float64),
            "robot0_joint_vel": np.array(data.qvel[robot._ref_joint_vel_indexes], dtype=np.float64),
        }
        if self.has_gripper:
            reading["robot0_gripper_qpos"] = np.array(data.qpos[robot._ref_gripper_joint_pos_indexes], dtype=np.float64)
        return reading

    def check_state_size(self, state: np.ndarray) -> np.ndarray:
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        expected = 1 + self.model.nq + self.model.nv
        if state.size != expected:
            raise SimulatorError(f"a state of this scene has {expected} numbers ([time, qpos, qvel]), got {state.size}")
        return state

    def restored(self) -> None:
        """After a state was set: what the MuJoCo state does not hold starts as after a reset (the
        gripper's command level, the solver's warm start), and the hand has not moved yet. The held
        orientation is kept: it belongs to the try, not to the physics."""
        if self.has_gripper:
            self.robot.gripper.current_action = np.zeros(self.robot.gripper.dof)
        self.data.qacc_warmstart[:] = 0.0
        self._last_hand = None

    def before_native(self) -> None:
        """A native action is about to run: remember the hand as `native` would."""
        self._last_hand = self.hand_position()

    def hand_position(self) -> np.ndarray:
        return self.data.site_xpos[self._site].copy()

    def hand_rotation(self) -> np.ndarray:
        return self.data.site_xmat[self._site].reshape(3, 3).copy()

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
        if action.orientation is not None:
            self._hold = rpy_to_matrix(action.orientation)
        current = self.data.site_xmat[self._site].reshape(3, 3)
        turn = ROTATION_GAIN * rotation_vector(self._hold @ current.T) / self.rotation_scale
        turn *= TURN_CAP / max(TURN_CAP, float(np.max(np.abs(turn))))
        native = [*delta, *turn]
        if self.has_gripper:
            # The Panda gripper's own state is a finger command in [-1, 1] (-1 open, +1 closed, as
            # ours); its action only says which way to move it. Move toward the commanded level.
            level = float(np.asarray(self.robot.gripper.current_action).reshape(-1)[-1])
            gap = float(np.clip(action.gripper, -1.0, 1.0)) - level
            native.append(0.0 if abs(gap) <= _GRIPPER_DEADBAND else float(np.sign(gap)))
        return np.asarray(native, dtype=np.float64)

    def contacts(self) -> dict[str, float]:
        from faea.adapters.mujoco_geometry import robot_contacts

        return robot_contacts(self.model, self.data, self.robot_bodies)

    def robot_contact_forces(self) -> list[Contact]:
        from faea.adapters.mujoco_geometry import robot_contact_forces

        return robot_contact_forces(self.model, self.data, self.robot_bodies)

    def cameras(self, first: tuple[str, ...] = ("agentview",)) -> tuple[str, ...]:
        model = self.model
        names = [model.camera(i).name for i in range(model.ncam)]
        return tuple([n for n in first if n in names] + [n for n in names if n not in first])


def check_finite(env: Any) -> None:
    if not (np.all(np.isfinite(env.sim.data.qpos)) and np.all(np.isfinite(env.sim.data.qvel))):
        raise SimulatorError("MuJoCo reported unstable physics (the simulation diverged)")
