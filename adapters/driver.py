"""Episodes on any adapter: a settled reset, motion segments, and the state the model reads.

This is the one place that turns the shared action into control steps. The server's worker,
`faea replay` and the dataset export all run episodes through it, so a replay reproduces exactly
what a session did: the same settle steps after reset, the same step-by-step actions.

A *segment* (the contract's `Segment`, the type every caller builds: the step tool, the skills, replay)
holds one target (position, optional orientation, gripper) for up to ``max_steps``
control steps. It ends early when the hand is within ``tolerance`` (and the orientation within
``angle_tolerance``), or when the hand has *stalled*: less than `STALL_PROGRESS` metres closer to
the target over the last `STALL_WINDOW` steps while still farther than the reach radius, and
turned less than `STALL_TURN` degrees closer to a commanded orientation (checked every
`STALL_WINDOW` steps, so a segment stalls after 20 steps at the earliest). With a safety
`Supervisor` (`faea.adapters.safety`), a segment also ends at the first control step that breaks
one of its limits. A `stop` check (a cancelled call) ends it after the control step in which it
first answers true; the steps run so far count as usual.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from faea.adapters.base import Action, Adapter, StepInfo
from faea.adapters.safety import SafetyViolation, Supervisor
from faea.contract.errors import SimulatorError
from faea.contract.rotations import angle_between, rpy_to_matrix
from faea.contract.segment import Segment  # the one motion segment: what step's caller asks for, clipped

# A reset is settled once no object moves more than this per control step and none is faster
# than MOVING_SPEED (so that a settled state lists nothing as moving) ...
SETTLE_STEP = 0.001
# ... or after this many no-op control steps (LIBERO's init states settle in well under this).
SETTLE_CAP = 60
# The state lists objects faster than this (m/s) as `moving`.
MOVING_SPEED = 0.01
# A segment has stalled when the hand got less than STALL_PROGRESS closer over STALL_WINDOW steps.
STALL_WINDOW = 10
STALL_PROGRESS = 0.001
# ... unless it turned at least STALL_TURN degrees closer to a commanded orientation meanwhile.
STALL_TURN = 0.5
# Without a tolerance, `reached` means within this distance of the target.
REACH_RADIUS = 0.01
# Without an angle tolerance, `reached` means within this many degrees of a commanded orientation.
ANGLE_TOLERANCE = 3.0


def action_of(segment: Segment) -> Action:
    """The shared action a segment holds (its target already clipped to the workspace)."""
    position = (float(segment.target[0]), float(segment.target[1]), float(segment.target[2]))
    orientation = None if segment.orientation is None else tuple(float(v) for v in segment.orientation)
    return Action(position=position, gripper=segment.gripper, orientation=orientation)  # type: ignore[arg-type]


@dataclass(frozen=True)
class SegmentResult:
    steps: int
    distance: float
    reached: bool
    stalled: bool
    angle_error: float | None  # degrees, when the segment commanded an orientation
    success_at: int | None  # 1-based control step within the segment where success first held
    safety: SafetyViolation | None = None  # the limit that stopped the segment, if one did
    cancelled: bool = False  # the `stop` check ended it (the call was cancelled or timed out)


StepHook = Callable[[StepInfo], None]
StopCheck = Callable[[], bool]


def settle(adapter: Adapter, on_step: StepHook | None = None) -> int:
    """Run no-op control steps (hold the hand, gripper open) until every object is at rest.

    Only for adapters whose resets leave objects unsettled (`Adapter.settles`). Returns the number
    of steps run. These steps belong to the reset, not to the try: they are not counted against
    the episode limit.
    """
    if not adapter.settles:
        return 0
    limit = min(SETTLE_STEP * adapter.action_spec.control_hz, MOVING_SPEED)  # 1 mm per step, as a speed
    hold = Action(position=tuple(float(v) for v in adapter.hand_position()), gripper=-1.0)
    steps = 0
    # The first step always runs: an object placed above its rest height starts at zero speed.
    while steps < SETTLE_CAP and (steps == 0 or max(adapter.object_speeds().values(), default=0.0) > limit):
        info = adapter.apply(hold)
        steps += 1
        if on_step is not None:
            on_step(info)
    return steps


def reset_settled(adapter: Adapter, seed: int) -> int:
    """Reset to `seed` and settle; returns the settle steps."""
    adapter.reset(seed)
    return settle(adapter)


def moving(adapter: Adapter) -> list[str]:
    """The objects faster than `MOVING_SPEED`, in state order."""
    return [name for name, speed in adapter.object_speeds().items() if speed > MOVING_SPEED]


def observed_state(adapter: Adapter) -> dict[str, Any]:
    """The state the model reads: the adapter's fields (numbers checked finite) plus ``moving`` when any move."""
    state = adapter.state()
    for name, value in state.items():
        numbers = np.asarray(value)
        if numbers.dtype.kind == "f" and not np.all(np.isfinite(numbers)):
            raise SimulatorError(f"the simulation diverged: state field {name!r} is not finite")
    still_moving = moving(adapter)
    if still_moving:
        state["moving"] = still_moving
    return state


def _angle_error(adapter: Adapter, orientation: Sequence[float] | None) -> float | None:
    if orientation is None:
        return None
    return angle_between(rpy_to_matrix(orientation), adapter.hand_rotation())


@dataclass
class _Progress:
    """A segment's stall check: the distance and angle error `STALL_WINDOW` steps ago."""

    distance: float = math.inf
    angle: float = math.inf

    def stalled(self, adapter: Adapter, segment: Segment, distance: float, radius: float, angle_limit: float) -> bool:
        # A hand still turning toward its orientation is not stalled, however still it holds.
        angle = _angle_error(adapter, segment.orientation)
        turning = angle is not None and angle > angle_limit and self.angle - angle >= STALL_TURN
        if distance > radius and self.distance - distance < STALL_PROGRESS and not turning:
            return True
        self.distance, self.angle = distance, math.inf if angle is None else angle
        return False


def run_segment(
    adapter: Adapter,
    segment: Segment,
    *,
    reach_radius: float = REACH_RADIUS,
    detect_stall: bool = True,
    stop_on_success: bool = False,
    on_step: StepHook | None = None,
    supervisor: Supervisor | None = None,
    stop: StopCheck | None = None,
) -> SegmentResult:
    """Hold `segment` until it ends (see the module docstring); `on_step` sees every control step.

    Replay runs recorded segments with ``detect_stall=False`` and no tolerance: exactly the
    recorded number of steps.
    """
    target = np.asarray(segment.target, dtype=np.float64)
    angle_limit = ANGLE_TOLERANCE if segment.angle_tolerance is None else segment.angle_tolerance
    action = action_of(segment)
    progress = _Progress()
    success_at = None
    stalled = False
    violation = None
    cancelled = False
    steps = 0
    while steps < segment.max_steps:
        info = adapter.apply(action)
        steps += 1
        if on_step is not None:
            on_step(info)
        if supervisor is not None:
            violation = supervisor.check(steps)
        if info.success and success_at is None:
            success_at = steps
            if stop_on_success:
                break
        if violation is not None:
            break
        if stop is not None and stop():
            cancelled = True
            break
        # The distance costs a few microseconds: only when a tolerance or a stall check needs it.
        if segment.tolerance is None and not (detect_stall and steps % STALL_WINDOW == 0):
            continue
        distance = float(np.linalg.norm(adapter.hand_position() - target))
        if segment.tolerance is not None and distance <= segment.tolerance:
            error = _angle_error(adapter, segment.orientation)
            if error is None or error <= angle_limit:
                break
        if detect_stall and steps % STALL_WINDOW == 0:
            stalled = progress.stalled(adapter, segment, distance, reach_radius, angle_limit)
            if stalled:
                break
    radius = reach_radius if segment.tolerance is None else segment.tolerance
    ended = _ended(adapter, segment, steps, radius, angle_limit, stalled, success_at, violation)
    return replace(ended, cancelled=True) if cancelled else ended


def _ended(
    adapter: Adapter,
    segment: Segment,
    steps: int,
    radius: float,
    angle_limit: float,
    stalled: bool,
    success_at: int | None,
    violation: SafetyViolation | None,
) -> SegmentResult:
    """How a segment ended: where the hand is now against its target and orientation."""
    distance = float(np.linalg.norm(adapter.hand_position() - np.asarray(segment.target, dtype=np.float64)))
    if not np.isfinite(distance):
        raise SimulatorError("the simulation diverged: the end-effector position is not finite")
    error = _angle_error(adapter, segment.orientation)
    reached = distance <= radius and (error is None or error <= angle_limit)
    return SegmentResult(steps, distance, reached, stalled and not reached, error, success_at, violation)


def run_segments(
    adapter: Adapter,
    segments: Sequence[Segment],
    *,
    reach_radius: float = REACH_RADIUS,
    on_step: StepHook | None = None,
    steps_left: int | None = None,
    supervisor: Supervisor | None = None,
    stop: StopCheck | None = None,
) -> list[SegmentResult]:
    """Run segments in order; stop after the first that stalls, misses, breaks a safety limit or is
    cancelled (`stop`), or at the step success holds.

    `steps_left` caps the control steps of all segments together (the episode limit): a segment
    is shortened to what is left, and none runs once nothing is.
    """
    results: list[SegmentResult] = []
    budget = steps_left
    for segment in segments:
        if budget is not None:
            if budget <= 0:
                break
            if segment.max_steps > budget:
                segment = segment.model_copy(update={"max_steps": budget})
        result = run_segment(
            adapter,
            segment,
            reach_radius=reach_radius,
            stop_on_success=len(segments) > 1,
            on_step=on_step,
            supervisor=supervisor,
            stop=stop,
        )
        results.append(result)
        if budget is not None:
            budget -= result.steps
        ended = result.success_at is not None or result.stalled or not result.reached
        if ended or result.safety is not None or result.cancelled:
            break
    return results
