"""A conformance check every registered adapter must pass (in the spirit of Gymnasium's check_env).

`check_adapter` returns a list of problems (empty when the adapter conforms), so one run reports
everything that is wrong rather than the first assertion.
"""

from __future__ import annotations

import itertools
import math
import reprlib
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from faea.adapters import driver
from faea.adapters.base import Action, ActionSpec, Adapter
from faea.adapters.registry import BenchmarkUnavailableError, get_benchmark
from faea.contract.errors import SimulatorError
from faea.contract.rotations import angle_between, matrix_to_rpy, rpy_to_matrix

# A task whose simulator or assets are missing here is reported with this prefix, not as broken.
UNAVAILABLE = "unavailable here: "

_FINITE_TYPES = (int, float)
_SHORT = reprlib.Repr()  # a value quoted in a problem: a megabyte field stays a line
_SHORT.maxstring, _SHORT.maxlist, _SHORT.maxother = 60, 8, 60
_shown = _SHORT.repr


def _flat_numbers(value: Any) -> list[float] | None:
    """The numbers in a state field, or None if it is not a number or a flat list of numbers."""
    if isinstance(value, bool):
        return [float(value)]
    if isinstance(value, _FINITE_TYPES):
        return [float(value)]
    if isinstance(value, list) and all(isinstance(v, _FINITE_TYPES) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return None


def check_state(state: Any) -> list[str]:
    problems = []
    if not isinstance(state, dict) or not state:
        return [f"state() must return a non-empty dict, got {type(state).__name__}"]
    for name, value in state.items():
        if name.endswith("_quat"):
            problems.append(f"state field {name!r}: rotations are reported as <name>_rpy, never quaternions")
        numbers = _flat_numbers(value)
        if numbers is None:
            problems.append(f"state field {name!r} is not a number or a flat list of numbers: {_shown(value)}")
        elif not all(math.isfinite(v) for v in numbers):
            problems.append(f"state field {name!r} is not finite: {_shown(value)}")
    return problems


def check_action_spec(spec: Any) -> list[str]:
    if not isinstance(spec, ActionSpec):
        return [f"action_spec must be an ActionSpec, got {type(spec).__name__}"]
    problems = []
    low, high = np.asarray(spec.position_low), np.asarray(spec.position_high)
    if low.shape != (3,) or high.shape != (3,) or not np.all(low < high):
        problems.append(
            f"workspace bounds must be 3 numbers each with low < high: {spec.position_low} / {spec.position_high}"
        )
    if not spec.control_hz > 0:
        problems.append(f"control_hz must be positive: {spec.control_hz}")
    if not spec.max_episode_steps > 0:
        problems.append(f"max_episode_steps must be positive: {spec.max_episode_steps}")
    if not spec.frame:
        problems.append("the action frame must be described")
    if (spec.reach_center is None) != (spec.reach_radii is None):
        problems.append("reach_center and reach_radii go together")
    return problems


def check_scene(adapter: Adapter) -> list[str]:
    """The reset-time description: geometry with sizes, and speeds for every object it names."""
    problems = []
    scene = adapter.scene()
    if not isinstance(scene, dict):
        return [f"scene() must return a dict, got {type(scene).__name__}"]
    for name, entry in scene.get("geometry", {}).get("objects", {}).items():
        size = entry.get("size") if isinstance(entry, dict) else None
        if not (isinstance(size, list) and len(size) == 3 and all(v >= 0 for v in size)):
            problems.append(f"geometry of {name!r} needs a size of 3 half-extents >= 0, got {size!r}")
    speeds = adapter.object_speeds()
    if not all(isinstance(v, float) and math.isfinite(v) and v >= 0 for v in speeds.values()):
        problems.append(f"object_speeds() must map names to finite speeds >= 0: {speeds!r}")
    rotation = adapter.hand_rotation()
    if np.asarray(rotation).shape != (3, 3) or not np.allclose(rotation @ np.asarray(rotation).T, np.eye(3), atol=1e-5):
        problems.append("hand_rotation() must be a 3x3 rotation matrix")
    elif "hand_rpy" in adapter.state():
        reported = np.asarray(adapter.state()["hand_rpy"])
        if angle_between(np.asarray(rotation), rpy_to_matrix(reported)) > 0.2:
            problems.append(
                f"hand_rpy {reported.tolist()} is not hand_rotation() ({matrix_to_rpy(rotation).round(1).tolist()})"
            )
    return problems


def workspace_probes(spec: ActionSpec) -> list[np.ndarray]:
    """The 8 corners and 6 face centres of the workspace box, each pulled into the workspace."""
    low, high = np.asarray(spec.position_low), np.asarray(spec.position_high)
    points = [np.array(corner) for corner in itertools.product(*zip(low, high, strict=True))]
    middle = (low + high) / 2
    for axis in range(3):
        for bound in (low[axis], high[axis]):
            face = middle.copy()
            face[axis] = bound
            points.append(face)
    return [spec.clip(p) for p in points]


def check_reach(
    adapter: Adapter, seed: int = 0, max_steps: int = 200, tolerance: float = 0.01
) -> tuple[list[str], list[str]]:
    """Drive from reset to each workspace probe: every one must be reached within `tolerance`.

    Returns the problems (a probe missed with nothing touching the robot: beyond the arm's reach)
    and the probes blocked by the scene (missed while touching an object or fixture: a table, a
    door; the scene's obstacles are not the workspace's business).
    """
    problems, blocked = [], []
    for point in workspace_probes(adapter.action_spec):
        driver.reset_settled(adapter, seed)
        target = (float(point[0]), float(point[1]), float(point[2]))
        segment = driver.Segment(target=target, gripper=-1.0, max_steps=max_steps, tolerance=0.003)
        ran = driver.run_segment(adapter, segment, detect_stall=False)
        if ran.distance <= tolerance:
            continue
        where = f"{np.round(point, 3).tolist()}: the hand stops {ran.distance:.3f} m short"
        touching = adapter.contacts()
        if touching:
            blocked.append(f"{where}, blocked by {', '.join(sorted(touching))}")
        else:
            problems.append(f"{where}, out of the arm's reach")
    return problems, blocked


def check_adapter(
    adapter: Adapter, seed: int = 0, steps: int = 10, image_size: tuple[int, int] = (64, 48)
) -> list[str]:
    """Seeded determinism, finite named state, bounds honoured, render shape, boolean success."""
    problems = check_action_spec(adapter.action_spec)
    if problems:
        return problems
    spec = adapter.action_spec

    adapter.reset(seed)
    first = adapter.state()
    problems += check_state(first)
    problems += check_scene(adapter)
    adapter.reset(seed + 1)
    adapter.reset(seed)
    if adapter.state() != first:
        problems.append(f"reset({seed}) twice gave different initial states")

    # Drive toward a corner far outside the workspace: the hand must stay inside the bounds.
    low, high = np.asarray(spec.position_low), np.asarray(spec.position_high)
    outside = spec.clip(high + (high - low))
    trajectory = []
    for i in range(steps):
        info = adapter.apply(Action(position=tuple(float(v) for v in outside), gripper=1.0 if i % 2 else -1.0))
        if not isinstance(info.success, bool):
            problems.append(f"apply() must report success as a bool, got {type(info.success).__name__}")
            break
        trajectory.append(adapter.state())
    margin = 0.05 * (high - low)  # physics may overshoot the mocap bound slightly
    hand = adapter.hand_position()
    if np.any(hand < low - margin) or np.any(hand > high + margin):
        problems.append(f"hand {hand.round(3).tolist()} left the workspace {spec.position_low}..{spec.position_high}")
    for state in trajectory[-1:]:
        problems += check_state(state)

    adapter.reset(seed)
    replayed = []
    for i in range(steps):
        adapter.apply(Action(position=tuple(float(v) for v in outside), gripper=1.0 if i % 2 else -1.0))
        replayed.append(adapter.state())
    if replayed != trajectory:
        problems.append("the same actions from the same seed gave different states (not deterministic)")

    if not isinstance(adapter.success(), bool):
        problems.append(f"success() must return a bool, got {type(adapter.success()).__name__}")
    if not adapter.cameras:
        problems.append("an adapter must offer at least one camera")
    width, height = image_size
    for camera in adapter.cameras[:2]:
        image = adapter.render(camera, width, height)
        if not isinstance(image, np.ndarray) or image.shape != (height, width, 3) or image.dtype != np.uint8:
            shape = getattr(image, "shape", None)
            problems.append(
                f"render({camera!r}, {width}, {height}) must be uint8 of shape {(height, width, 3)}, got {shape}"
            )
    return problems


def check_benchmark(
    name: str, tasks: list[str] | None = None, wrap: Callable[[list[str]], Iterable[str]] | None = None
) -> dict[str, list[str]]:
    """Run `check_adapter` over a benchmark's tasks (default: all but fault-injection ones).

    `wrap` wraps the task list as it is iterated (a progress bar, say).
    """
    benchmark = get_benchmark(name)
    ids = tasks or [t.id for t in benchmark.tasks() if t.suite != "faults"]
    report = {}
    for task_id in wrap(ids) if wrap else ids:
        try:
            adapter = benchmark.make(task_id)
        except BenchmarkUnavailableError as exc:  # e.g. an asset pack that is not installed
            report[task_id] = [f"{UNAVAILABLE}{exc}"]
            continue
        except SimulatorError as exc:  # this task is broken; the check goes on with the next
            report[task_id] = [f"the simulator could not be built: {exc}"]
            continue
        try:
            report[task_id] = check_adapter(adapter)
        except SimulatorError as exc:
            report[task_id] = [f"the simulator failed during the check: {exc}"]
        finally:
            adapter.close()
    return report
