"""A conformance check every registered adapter must pass (in the spirit of Gymnasium's check_env).

`check_adapter` returns a list of problems (empty when the adapter conforms), so one run reports
everything that is wrong rather than the first assertion.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from faea.adapters.base import Action, ActionSpec, Adapter
from faea.adapters.registry import BenchmarkUnavailableError, get_benchmark

# A task whose simulator or assets are missing here is reported with this prefix, not as broken.
UNAVAILABLE = "unavailable here: "

_FINITE_TYPES = (int, float)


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
        numbers = _flat_numbers(value)
        if numbers is None:
            problems.append(f"state field {name!r} is not a number or a flat list of numbers: {value!r}")
        elif not all(math.isfinite(v) for v in numbers):
            problems.append(f"state field {name!r} is not finite: {value!r}")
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
    return problems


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


def check_benchmark(name: str, tasks: list[str] | None = None) -> dict[str, list[str]]:
    """Run `check_adapter` over a benchmark's tasks (default: all but fault-injection ones)."""
    benchmark = get_benchmark(name)
    ids = tasks or [t.id for t in benchmark.tasks() if t.suite != "faults"]
    report = {}
    for task_id in ids:
        try:
            adapter = benchmark.make(task_id)
        except BenchmarkUnavailableError as exc:  # e.g. an asset pack that is not installed
            report[task_id] = [f"{UNAVAILABLE}{exc}"]
            continue
        try:
            report[task_id] = check_adapter(adapter)
        finally:
            adapter.close()
    return report
