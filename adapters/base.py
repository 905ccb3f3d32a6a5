"""The adapter contract: one simulator instance behind one small interface.

Every simulator (MetaWorld, LIBERO, robosuite, ManiSkill, the fake) is reached only through
`Adapter` and `Benchmark`. The server never imports a simulator; it drives an adapter inside a
worker process and speaks the shared action abstraction:

* an absolute end-effector target ``[x, y, z]`` in metres, in the frame the adapter's
  `ActionSpec` states, and
* ``gripper`` in [-1, 1]: -1 fully open, +1 fully closed, for every simulator.

The adapter converts that to its native controller (MetaWorld: mocap deltas).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

GRIPPER_CONVENTION = "gripper in [-1, 1]: -1 fully open, +1 fully closed"

# Privileged state is rounded for the reader (a model reading JSON): 0.1 mm is far below what any
# of these tasks needs, and it keeps a MetaWorld observation near 100 tokens.
STATE_DECIMALS = 4


class SimulatorError(RuntimeError):
    """The simulator could not carry out a request (unstable physics, a bad internal state).

    The worker reports it to the server as a tool error; the try must be reset afterwards.
    """


class UnknownTaskError(KeyError):
    """A task id that the benchmark does not have; the message lists the valid ones."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class TaskInfo:
    """One entry of a benchmark's task catalogue."""

    id: str
    instruction: str
    suite: str


@dataclass(frozen=True)
class ActionSpec:
    """What the shared action means for this simulator; shown to the model on `reset`."""

    frame: str
    position_low: tuple[float, float, float]
    position_high: tuple[float, float, float]
    control_hz: float
    max_episode_steps: int
    out_of_bounds: str = "clipped to the workspace bounds; the step result says so"
    gripper: str = GRIPPER_CONVENTION
    orientation: str | None = None
    notes: str = ""

    def describe(self) -> dict[str, Any]:
        """A compact description for the model (drops empty fields)."""
        described = {
            "target": "absolute end-effector position [x, y, z] in metres",
            **{k: v for k, v in asdict(self).items() if v not in (None, "")},
        }
        described["position_low"] = list(self.position_low)
        described["position_high"] = list(self.position_high)
        return described

    def clip(self, position: np.ndarray) -> np.ndarray:
        return np.clip(position, self.position_low, self.position_high)


@dataclass(frozen=True)
class Action:
    """One shared action: absolute end-effector target plus gripper command."""

    position: tuple[float, float, float]
    gripper: float
    orientation: tuple[float, ...] | None = None


@dataclass
class StepInfo:
    """What one control step reports back besides the state."""

    success: bool
    extra: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Adapter(Protocol):
    """One live simulator instance for one task."""

    task: TaskInfo
    action_spec: ActionSpec
    cameras: tuple[str, ...]

    def reset(self, seed: int) -> None:
        """Start an episode; `seed` is a random seed or the benchmark's init-state index."""

    def apply(self, action: Action) -> StepInfo:
        """Run exactly one control step toward `action` (already clipped to the workspace)."""

    def state(self) -> dict[str, Any]:
        """Privileged state as named, finite, rounded fields (lists of floats or floats)."""

    def hand_position(self) -> np.ndarray:
        """The end-effector position in the action frame, unrounded (for target tolerance)."""

    def success(self) -> bool:
        """The benchmark's own success signal for the current episode."""

    def render(self, camera: str, width: int, height: int) -> np.ndarray:
        """An RGB image, uint8, shape (height, width, 3)."""

    def close(self) -> None:
        """Release the simulator."""


@runtime_checkable
class Benchmark(Protocol):
    """A named collection of tasks that can build adapters."""

    name: str

    def tasks(self) -> list[TaskInfo]:
        """The task catalogue, in a stable order."""

    def make(self, task_id: str) -> Adapter:
        """Build a live adapter; raises `UnknownTaskError` for a task id not in `tasks()`."""


def rounded(values: Any, decimals: int = STATE_DECIMALS) -> Any:
    """Round an array or a scalar into plain JSON-ready floats (``-0.0`` becomes ``0.0``)."""
    array = np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0
    return array.tolist() if array.ndim else float(array)


def find_task(tasks: list[TaskInfo], task_id: str, benchmark: str) -> TaskInfo:
    """Look a task up by id, or fail listing the valid ids."""
    for task in tasks:
        if task.id == task_id:
            return task
    shown = ", ".join(t.id for t in tasks[:60])
    more = f" (and {len(tasks) - 60} more; see `faea tasks --benchmark {benchmark}`)" if len(tasks) > 60 else ""
    raise UnknownTaskError(f"unknown task {task_id!r} for benchmark {benchmark!r}; valid tasks: {shown}{more}")
