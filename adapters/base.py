"""The adapter contract: one simulator instance behind one small interface.

Every simulator (MetaWorld, LIBERO, robosuite, ManiSkill, the fake) is reached only through
`Adapter` and `Benchmark`. The server never imports a simulator; it drives an adapter inside a
worker process and speaks the shared action abstraction:

* an absolute end-effector target ``[x, y, z]`` in metres, in the frame the adapter's
  `ActionSpec` states;
* optionally an absolute hand orientation ``[roll, pitch, yaw]`` in degrees, world frame,
  extrinsic XYZ (`faea.contract.rotations`), where the arm allows it; omitted, the hand holds the
  orientation it was last commanded (initially its orientation after reset);
* ``gripper`` in [-1, 1]: -1 fully open, +1 fully closed, for every simulator.

The adapter converts that to its native controller (MetaWorld: mocap deltas; robosuite and
LIBERO: OSC_POSE deltas; ManiSkill: ``pd_ee_pose``). Rotations in the state are ``*_rpy`` fields
in the same convention, never quaternions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from faea.contract.action import ActionSpace as ActionSpec  # the action space is part of the tool contract
from faea.contract.errors import SimulatorError, UnknownNameError
from faea.contract.results import STATE_RESOLUTION

__all__ = [
    "Action",
    "ActionSpec",
    "Adapter",
    "Benchmark",
    "Restorable",
    "SimulatorError",
    "StepInfo",
    "TaskInfo",
    "UnknownTaskError",
    "find_task",
    "outside_workspace",
    "rounded",
]


# Privileged state is rounded for the reader (a model reading JSON) to the contract's resolution.
STATE_DECIMALS = round(-math.log10(STATE_RESOLUTION))


class UnknownTaskError(UnknownNameError):
    """A task id that the benchmark does not have; the message lists the valid ones."""


@dataclass(frozen=True)
class TaskInfo:
    """One entry of a benchmark's task catalogue."""

    id: str
    instruction: str
    suite: str
    needs: str = ""  # what must be installed or downloaded first (e.g. a ManiSkill asset pack); "" = nothing


@dataclass(frozen=True)
class Action:
    """One shared action: absolute end-effector target, optional orientation, gripper command."""

    position: tuple[float, float, float]
    gripper: float
    orientation: tuple[float, float, float] | None = None  # [roll, pitch, yaw] degrees; None: hold


@dataclass(frozen=True)
class StepInfo:
    """What one control step reports back besides the state."""

    success: bool
    native: tuple[float, ...] = ()  # the action the adapter actually sent the simulator
    reward: float | None = None  # the benchmark's own reward, where it has one


@runtime_checkable
class Adapter(Protocol):
    """One live simulator instance for one task.

    Units: metres, seconds, degrees (rotations), radians or metres for joint positions as the
    simulator defines them. Positions are in the frame `action_spec.frame` states.
    """

    task: TaskInfo
    action_spec: ActionSpec
    cameras: tuple[str, ...]
    # True where a reset can leave objects in mid-air or unsettled (placed above their rest height,
    # at zero velocity): then at least one no-op step runs before the try (`driver.settle`).
    settles: bool
    # True where `reset(seed)` brings this simulator to exactly the state a freshly built one
    # reaches with `reset(seed)`, whatever ran before: a warm worker then resets it for the next
    # session of the same task instead of building it again. Claim it only with a test that
    # compares trajectories bit for bit (tests/server/test_pool.py); False rebuilds every session.
    clean_reset: bool

    def reset(self, seed: int) -> None:
        """Start an episode; `seed` is a random seed or the benchmark's init-state index."""

    def apply(self, action: Action) -> StepInfo:
        """Run exactly one control step toward `action` (already clipped to the workspace)."""

    def state(self) -> dict[str, Any]:
        """Privileged state as named, finite, rounded fields (numbers, booleans, flat lists of numbers).

        Positions are ``<name>_pos``, rotations ``<name>_rpy`` (`rotations.rpy`), the hand is ``hand``.
        """

    def scene(self) -> dict[str, Any]:
        """What does not change within a try, given once at reset: geometry and the goal.

        ``objects``: ``{name: {"size": half-extents [x, y, z] in the object's own frame, "center":
        the box centre relative to the object's origin, in its frame}}``; ``joints``: articulations
        (``of``, ``type``, ``range``, which end is open/closed or on/off, ``handle_pos``); ``regions``:
        goal regions with their half-extents; ``goal``: the benchmark's structured goal. Keys the
        simulator cannot fill are left out.
        """

    def object_speeds(self) -> dict[str, float]:
        """Linear speed (m/s) of each object the state reports, by the name the state uses."""

    def contacts(self) -> dict[str, float]:
        """What touches the robot now: each object or fixture, with its normal force in newtons."""

    def hand_position(self) -> np.ndarray:
        """The end-effector position in the action frame, unrounded (for target tolerance)."""

    def hand_rotation(self) -> np.ndarray:
        """The end-effector rotation matrix (3x3) in the world frame."""

    def success(self) -> bool:
        """The benchmark's own success signal for the current episode."""

    def render(self, camera: str, width: int, height: int, quality: str = "interactive") -> np.ndarray:
        """An RGB image, uint8, shape (height, width, 3), upright (row 0 at the top), of the benchmark's own
        visual geometry. `quality` ``"benchmark"``: lit, shadowed and antialiased as the benchmark's own
        renderer draws it (dataset exports); ``"interactive"``: the same scene, faster where the
        benchmark's settings cost much (`faea.adapters.mujoco_render`)."""

    def close(self) -> None:
        """Release the simulator."""


@runtime_checkable
class Proprioceptive(Protocol):
    """An optional capability: the robot as the benchmark's own observation reports it (its key names,
    frames and conventions, e.g. robosuite's ``robot0_eef_quat`` as [x, y, z, w]); what its datasets
    store. The dataset export records it at every step when the adapter has it."""

    def proprioception(self) -> dict[str, np.ndarray]: ...


@runtime_checkable
class FixedScenes(Protocol):
    """An optional capability: `reset` takes only seeds ``0 .. scene_count - 1`` (LIBERO's init states);
    without it, any non-negative seed is a scene."""

    @property
    def scene_count(self) -> int: ...


@runtime_checkable
class Restorable(Protocol):
    """An optional capability: the simulator's full state, read and restored, and native actions.

    The dataset export checks for it (``isinstance(adapter, Restorable)``); adapters without it
    export to LeRobot only. `sim_state` is the state in the simulator's own form: MuJoCo
    simulators a flat float64 array (robosuite and LIBERO: ``sim.get_state().flatten()``, i.e.
    ``[time, qpos, qvel]``; MetaWorld: ``[qpos, qvel, mocap_pos, mocap_quat]``), ManiSkill its
    ``get_state_dict()`` (nested dict of arrays). After ``reset(seed)`` and
    ``set_sim_state(s)``, `apply_native` with the recorded native actions reproduces the
    recorded steps exactly. Controller internals the state does not hold (robosuite's gripper
    command level, MuJoCo's solver warm start) are reset to their values after a reset.
    """

    def sim_state(self) -> Any:
        """The simulator's full physical state now."""

    def set_sim_state(self, state: Any) -> None:
        """Restore a state `sim_state` returned (in a simulator reset to the same seed)."""

    def apply_native(self, native: Any) -> StepInfo:
        """Run one control step with a native action as `StepInfo.native` reports it."""

    def env_description(self) -> dict[str, Any]:
        """How to rebuild this simulator outside faea: ``env_name``, ``env_type`` (robomimic's:
        1 robosuite, 2 gym, 3 ManiSkill), ``env_kwargs``, ``robot``, and where they exist
        ``model_file`` (the MuJoCo XML of the current scene), ``bddl`` and ``problem_info`` (LIBERO)."""


@runtime_checkable
class Benchmark(Protocol):
    """A named collection of tasks that can build adapters."""

    name: str

    def tasks(self) -> list[TaskInfo]:
        """The task catalogue, in a stable order."""

    def make(self, task_id: str, max_episode_steps: int | None = None) -> Adapter:
        """Build a live adapter; raises `UnknownTaskError` for a task id not in `tasks()`.

        `max_episode_steps` replaces the benchmark's own per-try limit (None keeps it).
        """


def outside_workspace(spec: ActionSpec, point: Any, slack: float = 0.02) -> bool:
    """Whether a point lies more than `slack` metres outside the workspace (the box cut by the reach),
    its height taken into the box (what lies low is reached from above): the hand cannot get there, to
    take an object or to set one down."""
    point = np.asarray(point, dtype=np.float64)
    # Below the lowest the hand goes is reached from above (an object lying on the table).
    point[2] = min(max(point[2], spec.position_low[2]), spec.position_high[2])
    return bool(np.linalg.norm(spec.clip(point) - point) > slack)


def rounded(values: Any, decimals: int = STATE_DECIMALS) -> Any:
    """Round an array or a scalar into plain JSON-ready floats (``-0.0`` becomes ``0.0``)."""
    array = np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0
    return array.tolist() if array.ndim else float(array)


def find_task(tasks: list[TaskInfo], task_id: str, benchmark: str) -> TaskInfo:
    """Look a task up by id, or fail with the nearest ids and where the whole list is."""
    import difflib

    for task in tasks:
        if task.id == task_id:
            return task
    ids = [t.id for t in tasks]
    near = difflib.get_close_matches(str(task_id), ids, n=3, cutoff=0.5)
    hint = f"did you mean {' or '.join(repr(n) for n in near)}? " if near else ""
    if len(ids) <= 12:
        listed = f"valid tasks: {', '.join(ids)}"
    else:
        listed = f"`faea tasks --benchmark {benchmark}` lists all {len(ids)}"
    raise UnknownTaskError(f"unknown task {str(task_id)[:200]!r} for benchmark {benchmark!r}; {hint}{listed}")
