"""A `step` call's segments, checked and clipped, and its result as the model reads it.

Split from `faea.server.session.session` so that the session keeps the try's bookkeeping and this module
the shape of one call: validation (what was wrong, what is valid), clipping to the workspace, the
per-segment summary, why a chain stopped, and the safety supervisor's record of a stopped segment.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from faea.adapters.base import ActionSpec
from faea.adapters.driver import SegmentResult
from faea.adapters.safety import SafetyLimits
from faea.contract.errors import FaeaError
from faea.contract.segment import Segment
from faea.server import protocol

MAX_SAFETY_EVENTS = 100  # meta.json lists at most this many violations (all are counted)


class SegmentError(FaeaError):
    """A segment the session cannot run; the message says what to send instead."""


def build_segment(
    request: Segment, index: int, total: int, spec: ActionSpec, benchmark: str
) -> tuple[Segment, list[float] | None]:
    """The segment the simulator runs, clipped to the workspace, and the clipped target when clipping
    changed it. Lengths, ranges and finiteness were checked when `request` was made (`faea.contract.segment`);
    what depends on the simulator is checked here."""
    where = f"segment {index + 1} of {total}: " if total > 1 else ""
    orientation = None
    if request.orientation is not None:
        if not spec.orientation_control:
            raise SegmentError(
                f"{where}orientation is not controllable on {benchmark}: {spec.orientation}. "
                "Call step again without `orientation`."
            )
        orientation = [float(v) for v in request.orientation]
    requested = np.asarray(request.target, dtype=np.float64)
    clipped = spec.clip(requested)
    # The same segment, its target clipped to the workspace (its fields were checked when it was made).
    segment = request.model_copy(update={"target": [float(v) for v in clipped], "orientation": orientation})
    changed = None if np.array_equal(clipped, requested) else [round(float(v), 4) for v in clipped]
    return segment, changed


def action_record(segment: Segment, steps: int) -> dict[str, Any]:
    """One action of episode.json: the clipped target as the simulator received it, and its steps."""
    record: dict[str, Any] = {"target": list(segment.target), "gripper": segment.gripper}
    if segment.orientation is not None:
        record["orientation"] = list(segment.orientation)
    record["steps"] = steps
    return record


def safety_record(ran: SegmentResult, steps_before: int) -> dict[str, Any] | None:
    """The supervisor's stop of a segment, its step counted in the try (`t`), or None."""
    if ran.safety is None:
        return None
    return {**ran.safety.describe(), "step": steps_before + ran.safety.step}


def segment_summary(ran: SegmentResult, steps_before: int) -> dict[str, Any]:
    summary: dict[str, Any] = {"steps": ran.steps, "reached": ran.reached, "distance": round(ran.distance, 4)}
    if ran.angle_error is not None:
        summary["angle_error"] = round(ran.angle_error, 1)
    if ran.stalled:
        summary["stalled"] = True
    safety = safety_record(ran, steps_before)
    if safety is not None:
        summary["safety"] = safety
    return summary


def why_chain_stopped(ran: list[SegmentResult], total: int) -> str:
    last = ran[-1]
    where = f"segment {len(ran)} of {total}"
    if last.success_at is not None:
        return f"success held at step {last.success_at} of {where}: the later segments were not run"
    if last.safety is not None:
        return f"the safety supervisor stopped {where}: the later segments were not run"
    if last.cancelled:
        return f"the call was stopped during {where}: the later segments were not run"
    if last.stalled:
        return f"{where} stalled (the hand stopped getting closer): the later segments were not run"
    return f"{where} did not reach its target: the later segments were not run"


def step_result(
    built: list[tuple[Segment, list[float] | None]],
    reply: protocol.StepReply,
    steps_before: int,
    remaining: int,
    limit: int,
    state: dict[str, Any],
    stopper: str,
    step_timeout: float,
) -> dict[str, Any]:
    """What `step` tells the model: the last segment's summary (each segment's, for a chain), success,
    t, the steps left of the `limit`, `state`, and notes on clipping, safety stops and who stopped it
    (`stopper`: "timeout", "operator" or "cancel", when its last segment did not run to its end)."""
    ran = reply.segments
    starts = [steps_before + sum(r.steps for r in ran[:i]) for i in range(len(ran))]
    ran_steps = sum(r.steps for r in ran)
    result: dict[str, Any] = {**segment_summary(ran[-1], starts[-1]), "steps": ran_steps}
    notes: list[str] = []
    if len(built) > 1:
        result["segments"] = [
            {**segment_summary(r, start), **({"clipped_target": c} if c else {})}
            for r, start, (_, c) in zip(ran, starts, built, strict=False)
        ]
        result.pop("safety", None)  # said once, in its segment
        if len(ran) < len(built):
            notes.append(why_chain_stopped(ran, len(built)))
    elif built[0][1] is not None:
        result["clipped_target"] = built[0][1]
    stopped = next((r for r in ran if r.safety is not None), None)
    if stopped is not None and stopped.safety is not None:
        notes.append(
            f"the safety supervisor stopped the motion at step {starts[ran.index(stopped)] + stopped.safety.step}: "
            f"{stopped.safety.sentence()}"
        )
        result["safety"] = safety_record(stopped, starts[ran.index(stopped)])
    if any(c for _, c in built):
        notes.append("a target was outside the workspace and was clipped to its bounds")
    if sum(s.max_steps for s, _ in built) > remaining and ran_steps == remaining:
        notes.append(f"only {remaining} control steps were left in this try's episode limit")
    t = steps_before + ran_steps
    result.update(success=reply.success, t=t, steps_left=limit - t, state=state)
    if reply.recorded_frames:
        result["recorded_frames"] = reply.recorded_frames
    if ran and ran[-1].cancelled:
        result["stopped_by"] = stopper
        if stopper == "timeout":
            notes.append(
                f"the step timeout (--step-timeout {step_timeout:g} s) stopped this call after "
                f"{ran_steps} control steps; they count in t and the episode"
            )
    if notes:
        result["notes"] = notes
    return result


@dataclass
class SafetyTally:
    """A session's safety record for meta.json: violations by limit, the first events, the peaks seen."""

    limits: SafetyLimits | None
    violations: dict[str, int] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    peaks: dict[str, float] = field(default_factory=dict)

    def add(self, ran: list[SegmentResult], peaks: dict[str, float], try_index: int, steps_before: int) -> None:
        """One step call's segments (run from `steps_before` in try `try_index`) and its peaks."""
        start = steps_before
        for segment in ran:
            record = safety_record(segment, start)
            start += segment.steps
            if record is None:
                continue
            self.violations[record["limit"]] = self.violations.get(record["limit"], 0) + 1
            if len(self.events) < MAX_SAFETY_EVENTS:
                self.events.append({"try": try_index, **record})
        for name, value in peaks.items():
            self.peaks[name] = round(max(self.peaks.get(name, 0.0), value), 3)

    @property
    def total(self) -> int:
        return sum(self.violations.values())

    def meta(self) -> dict[str, Any]:
        return {
            "limits": self.limits.describe() if self.limits is not None else {},
            "violations": dict(self.violations),
            "events": list(self.events),
            "peaks": dict(self.peaks),
        }
