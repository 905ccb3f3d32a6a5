"""robosuite 1.4's own single-arm tasks with the Panda (Lift, Stack, PickPlace*, NutAssembly*, Door, Wipe).

The shared action reaches robosuite's OSC_POSE controller through `faea.adapters.osc_arm.OscArm`
(shared with LIBERO): absolute position, optional orientation (held when not commanded), gripper.
Objects are reported by robosuite's own observable names (``cube_pos``), their rotations as
``*_rpy``; `scene` gives their sizes (from their collision geoms) and the task's success condition.

This module is named ``robosuite_suite`` so that it never shadows the ``robosuite`` package.
"""

from __future__ import annotations

import contextlib
import sys
from typing import Any

import numpy as np

from faea.adapters.base import ActionSpec, Adapter, StepInfo, TaskInfo, find_task, rounded
from faea.adapters.mujoco_geometry import body_box, body_speed
from faea.adapters.mujoco_render import MujocoCameras
from faea.adapters.osc_arm import OscArm, check_finite, import_robosuite
from faea.adapters.robosuite_goals import compartments, door_joints, pegs, stated_goal
from faea.adapters.sensing import Contact
from faea.contract.rotations import quat_to_matrix, rpy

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


# The workspace per task family: a box, (x, y) from the robot base and z from the table top
# (metres), cut by the Panda's reach pointing down: within PANDA_REACH_RADIUS of the base +
# PANDA_REACH_CENTER (the same sphere as ManiSkill's Panda). Every corner and face centre, pulled
# into the sphere, is reached within 1 cm or blocked only by the scene (conformance.check_reach).
WORKSPACES: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "": ((0.29, 0.85), (-0.37, 0.37), (0.019, 0.31)),  # Lift, Stack: the table in front
    "NutAssembly": (
        (0.30, 0.85),
        (-0.37, 0.37),
        (0.012, 0.28),
    ),  # low enough to grip a nut handle (2 cm thick) at its middle
    "PickPlace": ((0.30, 0.85), (-0.40, 0.65), (0.03, 0.32)),  # both bins, all of the left one; the far one from above
    "Door": ((0.309, 0.567), (-0.316, 0.06), (0.033, 0.33)),  # up to the door
    "Wipe": ((0.29, 0.85), (-0.37, 0.37), (-0.012, 0.25)),  # the tool presses 1 cm into the table to wipe
}
PANDA_REACH_CENTER = (-0.04, 0.0, 0.08)
PANDA_REACH_RADIUS = 0.815  # ManiSkill reaches 0.83 with its TCP; robosuite's grip site, 1.2 cm less low down

# robosuite's `_check_success`, in words (robosuite 1.4.0).
SUCCESS = {
    "Lift": "the cube's centre more than 0.04 m above the table top",
    "Stack": "cubeA lifted off the table, touching cubeB, and not held by the gripper",
    "PickPlace": "every object inside its own bin compartment (see <object>_goal_pos), below the bin's rim",
    "PickPlaceMilk": "the milk inside its bin compartment (Milk_goal_pos), below the bin's rim",
    "PickPlaceBread": "the bread inside its bin compartment (Bread_goal_pos), below the bin's rim",
    "PickPlaceCereal": "the cereal inside its bin compartment (Cereal_goal_pos), below the bin's rim",
    "PickPlaceCan": "the can inside its bin compartment (Can_goal_pos), below the bin's rim",
    "NutAssembly": "each nut within 0.03 m of its peg horizontally and resting low on it (below the peg's top)",
    "NutAssemblySquare": "the square nut within 0.03 m of its peg horizontally and resting low on it",
    "NutAssemblyRound": "the round nut within 0.03 m of its peg horizontally and resting low on it",
    "Door": "the door's hinge opened more than 0.3 rad",
    "Wipe": (
        "every marking on the table wiped off (geometry.markers, the state's markers_left): a marking is wiped "
        "when the tool passes over it pressed onto the table"
    ),
}

# The same conditions as numbers (`faea.contract.results.Thresholds`), robosuite's own values.
THRESHOLDS: dict[str, dict[str, Any]] = {
    "Lift": {"lift_m": 0.04},
    "NutAssembly": {"horizontal_m": 0.03, "at_rest": True},  # the nuts resting on their pegs
    "NutAssemblySquare": {"horizontal_m": 0.03, "at_rest": True},
    "NutAssemblyRound": {"horizontal_m": 0.03, "at_rest": True},
    "Door": {"angle_rad": 0.3},
}

# The Panda, pointing down, at the robosuite table: the wrist turns about ±160° about the
# vertical from its reset yaw (joint 7's range), and tilts tens of degrees.
PANDA_YAW_RANGE = (-150.0, 150.0)
PANDA_MAX_TILT = 45.0
PANDA_CLOSING_STEPS = 8  # robosuite's Panda fingers, open to closed, in control steps
PANDA_CLOSED_EMPTY = 0.002  # the finger gap (m) the state reads with the fingers closed on nothing (measured)
OSC_MAX_STEP = 0.05  # OSC_POSE's output_max: the most the hand moves per axis in a control step (m)


class RobosuiteAdapter(MujocoCameras):
    settles = True  # the placement samplers drop objects from up to 6 cm (nuts)
    clean_reset = True  # reset(seed) equals a new simulator's, bit for bit (tests/server/test_pool.py)

    def __init__(self, task: TaskInfo, max_episode_steps: int | None = None) -> None:
        robosuite = import_robosuite()
        self.task = task
        # Some tasks draw object sizes when built (Lift's cube), from NumPy's global generator:
        # seeded here, every process builds the same scene, so an episode replays elsewhere.
        np.random.seed(0)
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
        self._cameras = self._arm.views
        # frontview shows the robot and the table; agentview looks over the robot's shoulder.
        self.cameras = self._arm.cameras(("frontview", "agentview"))
        self._obs: dict[str, Any] = {}
        self.reset(0)
        self._bodies = self._object_bodies()
        self.action_spec = self._spec(max_episode_steps or TASKS[task.id][1])

    def _spec(self, max_episode_steps: int) -> ActionSpec:
        if self.task.id.startswith("PickPlace"):  # two bins side by side instead of a table
            table = (np.asarray(self._env.bin1_pos) + np.asarray(self._env.bin2_pos)) / 2
        else:
            table = np.asarray(self._env.table_offset, dtype=np.float64)
        low, high = self._workspace(table)
        return ActionSpec(
            frame=(
                "robosuite world frame (metres): x away from the robot base, y to the robot's left, z up; "
                f"table top centre at {rounded(table, 3)}"
            ),
            base_position=tuple(round(float(v), 3) for v in self._arm.robot.base_pos),
            position_low=low,
            position_high=high,
            reach_center=tuple(
                round(float(v), 3) for v in np.asarray(self._arm.robot.base_pos) + np.asarray(PANDA_REACH_CENTER)
            ),  # type: ignore[arg-type]
            reach_radii=(PANDA_REACH_RADIUS,) * 3,
            control_hz=float(self._env.control_freq),
            max_episode_steps=max_episode_steps,
            max_step_m=OSC_MAX_STEP,
            orientation_control=True,
            yaw_range_deg=PANDA_YAW_RANGE,
            max_tilt_deg=PANDA_MAX_TILT,
            closing_axis=(1.0, 0.0, 0.0) if self._arm.has_gripper else None,
            closing_steps=PANDA_CLOSING_STEPS if self._arm.has_gripper else None,
            gripper_closed_empty=PANDA_CLOSED_EMPTY if self._arm.has_gripper else None,
            has_gripper=self._arm.has_gripper,
            notes="gripper_opening is the finger gap in metres (about 0.08 open)" if self._arm.has_gripper else "",
        )

    def _workspace(self, table: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The box the hand reaches, pointing down (every corner and face centre within 1 cm, measured
        with the scene cleared; bench/reach.py). Relative to the robot base (x, y) and the table top (z)."""
        base = np.asarray(self._arm.robot.base_pos, dtype=np.float64)
        kind = max((k for k in WORKSPACES if self.task.id.startswith(k)), key=len)
        (x0, x1), (y0, y1), (z0, z1) = WORKSPACES[kind]
        low = (base[0] + x0, base[1] + y0, table[2] + z0)
        high = (base[0] + x1, base[1] + y1, table[2] + z1)
        return tuple(round(float(v), 3) for v in low), tuple(round(float(v), 3) for v in high)  # type: ignore[return-value]

    def _object_bodies(self) -> dict[str, int]:
        """The MuJoCo body of each object the state reports (robosuite names them ``<object>_main``)."""
        model = self._arm.model
        names = {model.body(i).name.lower(): i for i in range(model.nbody)}
        bodies = {}
        for field in self.state():
            if field.endswith("_pos") and not field.endswith("_goal_pos") and field != "hand_pos":
                obj = field.removesuffix("_pos")
                body = names.get(f"{obj.lower()}_main")
                if body is not None:
                    bodies[obj] = body
        return bodies

    def reset(self, seed: int) -> None:
        # robosuite draws object placements and joint noise from NumPy's global generator; this
        # process runs one simulator, so seeding it makes `reset(seed)` reproducible.
        np.random.seed(seed)
        self._obs = self._env.reset()
        self._arm.after_reset()

    def apply(self, action: Any) -> StepInfo:
        native = self._arm.native(action)
        self._obs, reward, _done, _info = self._env.step(native)
        check_finite(self._env)
        return StepInfo(success=self.success(), native=tuple(native.tolist()), reward=float(reward))

    # --- Restorable: full state and native actions (the dataset export) ---------------------

    def sim_state(self) -> np.ndarray:
        return self._arm.sim_state()

    def proprioception(self) -> dict[str, np.ndarray]:
        return self._arm.proprioception()

    def set_sim_state(self, state: Any) -> None:
        self._env.sim.set_state_from_flattened(self._arm.check_state_size(state))
        self._env.sim.forward()
        self._arm.restored()
        self._obs = self._env._get_observations(force_update=True)

    def apply_native(self, native: Any) -> StepInfo:
        action = np.asarray(native, dtype=np.float64).reshape(-1)
        self._arm.before_native()
        self._obs, reward, _done, _info = self._env.step(action)
        check_finite(self._env)
        return StepInfo(success=self.success(), native=tuple(action.tolist()), reward=float(reward))

    def env_description(self) -> dict[str, Any]:
        robosuite = import_robosuite()
        return {
            "env_name": self.task.id,
            "env_type": 1,  # robomimic's EnvType.ROBOSUITE_TYPE
            "env_kwargs": {
                "robots": "Panda",
                "controller_configs": robosuite.load_controller_config(default_controller="OSC_POSE"),
                "has_renderer": False,
                "has_offscreen_renderer": False,
                "use_camera_obs": False,
                "hard_reset": False,
                "ignore_done": True,
                "horizon": 10**6,
                "control_freq": float(self._env.control_freq),
            },
            "model_file": self._env.sim.model.get_xml(),
            "robot": "panda",
        }

    def state(self) -> dict[str, Any]:
        state: dict[str, Any] = {
            "hand_pos": rounded(self._arm.hand_position()),
            "hand_rpy": rpy(self._arm.hand_rotation()),
        }
        if self._arm.has_gripper:
            state["gripper_opening"] = rounded(self._arm.gripper_opening())
        for name, value in self._obs.items():
            # robosuite's object observables, minus the hand-relative duplicates and concatenations
            if name.startswith(("robot0_", "gripper_", "object-state")) or "_to_" in name:
                continue
            value = np.asarray(value, dtype=np.float64).reshape(-1)
            if name.endswith("quat") and value.size == 4:  # robosuite's quaternions are [x, y, z, w]
                state[name.removesuffix("quat").rstrip("_") + "_rpy"] = rpy(quat_to_matrix(value, "xyzw"))
            else:
                state[name] = rounded(value) if value.size > 1 else rounded(value[0])
        state.update(self._goals())
        if self.task.id == "Wipe":  # which markings are still there (indices into geometry.markers)
            wiped = self._env.wiped_markers
            state["markers_left"] = [i for i, marker in enumerate(self._markers()) if marker not in wiped]
        return state

    def _markers(self) -> list[Any]:
        return list(self._env.model.mujoco_arena.markers)

    def _marker_geometry(self) -> dict[str, Any]:
        """Wipe's markings: where each lies (the table top; drawn anew at every reset) and their radius."""
        data, model = self._env.sim.data, self._env.sim.model
        positions = [rounded(data.body_xpos[model.body_name2id(m.root_body)]) for m in self._markers()]
        return {"pos": positions, "radius": rounded(self._env.line_width / 2)}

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

    def scene(self) -> dict[str, Any]:
        """The objects' boxes, the fixtures and regions the goal names, and the goal (`robosuite_goals`)."""
        model, data = self._arm.model, self._arm.data
        objects = {name: body_box(model, body, data) for name, body in self._bodies.items()}
        geometry: dict[str, Any] = {"objects": objects}
        goals = self._goals()
        placed = [field.removesuffix("_goal_pos") for field in goals]
        if self.task.id == "Wipe":
            geometry["markers"] = self._marker_geometry()
        elif self.task.id.startswith("PickPlace"):
            geometry["regions"] = compartments(self._env, goals)
        elif self.task.id.startswith("NutAssembly"):
            objects.update(pegs(self._env, body_box))
        elif self.task.id == "Door":
            geometry["joints"] = door_joints(self._env)
        goal: dict[str, Any] = {**stated_goal(self.task.id, placed), "success": SUCCESS.get(self.task.id, "")}
        if self.task.id in THRESHOLDS:
            goal["thresholds"] = THRESHOLDS[self.task.id]
        return {"geometry": geometry, "goal": goal}

    def object_speeds(self) -> dict[str, float]:
        model, data = self._arm.model, self._arm.data
        return {name: body_speed(model, data, body) for name, body in self._bodies.items()}

    def contacts(self) -> dict[str, float]:
        return self._arm.contacts()

    def robot_contact_forces(self) -> list[Contact]:
        return self._arm.robot_contact_forces()

    def hand_position(self) -> np.ndarray:
        return self._arm.hand_position()

    def hand_rotation(self) -> np.ndarray:
        return self._arm.hand_rotation()

    def success(self) -> bool:
        return bool(self._env._check_success())

    def _close_simulator(self) -> None:
        self._env.close()


class RobosuiteBenchmark:
    name = "robosuite"
    depth_cameras = True  # its adapters render depth and give camera models (vision mode)

    def __init__(self) -> None:
        self._tasks = [TaskInfo(name, instruction, "robosuite") for name, (instruction, _) in TASKS.items()]

    def tasks(self) -> list[TaskInfo]:
        return list(self._tasks)

    def make(self, task_id: str, max_episode_steps: int | None = None) -> Adapter:
        return RobosuiteAdapter(find_task(self._tasks, task_id, self.name), max_episode_steps)
