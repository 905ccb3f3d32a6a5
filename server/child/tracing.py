"""The worker child's side of the dataset export: an episode re-run step by step, everything recorded.

A trace resets to the episode's seed and settles exactly as a session's reset does, then runs the
recorded segments exactly as `Replay` does (`driver.run_segment` with ``detect_stall=False``),
one control step at a time so that `TraceNext` can hand the steps over in chunks: a one-step
segment with no tolerance and no stall check is the same control step as one step of the longer
segment (the driver applies the held action once per step and decides nothing else). Before each
step it records the observation (named state, proprioception, camera images, optionally the
simulator's full state); after it, what the adapter sent (`StepInfo.native`), the reward and
success.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.adapters import driver
from faea.adapters.base import Adapter, Proprioceptive, Restorable, StepInfo
from faea.contract.errors import SimulatorError
from faea.contract.rotations import matrix_to_quat, matrix_to_rpy
from faea.contract.segment import Segment
from faea.server import protocol
from faea.server.child.state_digest import state_digest

# The state fields that hold the gripper, in the order they are looked for.
GRIPPER_FIELDS = ("gripper_opening", "gripper_closed")


def _restorable(adapter: Adapter, why: str) -> Restorable:
    if not isinstance(adapter, Restorable):
        raise SimulatorError(f"the {adapter.task.id} simulator cannot save and restore its state, needed {why}")
    return adapter


def _joints(adapter: Adapter) -> tuple[float, ...] | None:
    """The last step as joint targets, from adapters that offer it (ManiSkill: `joint_action`)."""
    joint_action = getattr(adapter, "joint_action", None)
    return joint_action() if callable(joint_action) else None


def gripper_reading(state: dict[str, Any]) -> float:
    for field in GRIPPER_FIELDS:
        if field in state:
            return float(state[field])
    return 0.0  # a tool instead of a gripper (robosuite's Wipe)


class Tracer:
    def __init__(self, adapter: Adapter, request: protocol.TraceStart) -> None:
        self.adapter = adapter
        self.request = request
        unknown = [c for c in request.cameras if c not in adapter.cameras]
        if unknown:
            raise SimulatorError(
                f"unknown camera(s) {', '.join(unknown)} for {adapter.task.id}; valid cameras: {', '.join(adapter.cameras)}"
            )
        self._segment = 0  # index into request.segments
        self._done_in_segment = 0  # control steps of that segment already run
        self._held: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the orientation the hand holds (deg)
        self.finished = False

    def start(self) -> protocol.TraceHead:
        adapter, request = self.adapter, self.request
        want_states = request.sim_states or request.restart
        restorable = _restorable(adapter, "for this export format") if want_states else None
        adapter.reset(request.seed)
        reset_state = restorable.sim_state() if restorable is not None and request.sim_states else None
        settled: list[protocol.SettleStep] = []

        def on_settle(info: StepInfo) -> None:
            state = restorable.sim_state() if restorable is not None and request.sim_states else None
            settled.append(protocol.SettleStep(info.native, info.reward, bool(info.success), state, _joints(adapter)))

        driver.settle(adapter, on_step=on_settle)
        if request.restart and restorable is not None:
            restorable.set_sim_state(restorable.sim_state())
        self._held = tuple(float(v) for v in matrix_to_rpy(adapter.hand_rotation()))  # type: ignore[assignment]
        description = adapter.env_description() if isinstance(adapter, Restorable) else {}
        return protocol.TraceHead(
            instruction=adapter.task.instruction,
            control_hz=adapter.action_spec.control_hz,
            cameras=tuple(request.cameras),
            settle=settled,
            reset_sim_state=reset_state,
            environment=description,
            total_steps=sum(s.max_steps for s in request.segments),
        )

    def observe(self) -> protocol.Observation:
        adapter, request = self.adapter, self.request
        state = adapter.state()
        images = {
            camera: adapter.render(camera, request.width, request.height, request.quality) for camera in request.cameras
        }
        sim_state = adapter.sim_state() if request.sim_states and isinstance(adapter, Restorable) else None
        proprio = adapter.proprioception() if isinstance(adapter, Proprioceptive) else {}
        return protocol.Observation(
            state=state,
            hand_pos=tuple(float(v) for v in adapter.hand_position()),  # type: ignore[arg-type]
            hand_quat=tuple(float(v) for v in matrix_to_quat(adapter.hand_rotation())),  # type: ignore[arg-type]
            gripper=gripper_reading(state),
            images=images,
            sim_state=sim_state,
            proprio=proprio,
        )

    def next(self, max_steps: int) -> protocol.TraceChunk:
        segments = self.request.segments
        steps: list[protocol.TracedStep] = []
        while len(steps) < max_steps and self._segment < len(segments):
            segment = segments[self._segment]
            if self._done_in_segment >= segment.max_steps:
                self._segment, self._done_in_segment = self._segment + 1, 0
                continue
            steps.append(self._one_step(segment))
            self._done_in_segment += 1
        while self._segment < len(segments) and self._done_in_segment >= segments[self._segment].max_steps:
            self._segment, self._done_in_segment = self._segment + 1, 0
        final, digest = None, ""
        if self._segment >= len(segments) and not self.finished:
            self.finished = True
            final, digest = self.observe(), state_digest(self.adapter)[0]
        return protocol.TraceChunk(steps, final, digest)

    def _one_step(self, segment: Segment) -> protocol.TracedStep:
        observation = self.observe()
        if segment.orientation is not None:
            self._held = tuple(float(v) for v in segment.orientation)  # type: ignore[assignment]
        seen: list[StepInfo] = []
        one = segment.model_copy(update={"max_steps": 1, "tolerance": None, "angle_tolerance": None})
        driver.run_segment(self.adapter, one, detect_stall=False, on_step=seen.append)
        (info,) = seen
        action = tuple(float(v) for v in (*segment.target, *self._held, segment.gripper))
        return protocol.TracedStep(observation, action, info.native, info.reward, info.success, _joints(self.adapter))


def replay_native(adapter: Adapter, request: protocol.ReplayNative) -> protocol.NativeReplayReply:
    """Restore a recorded first state and run recorded native actions (the HDF5 check)."""
    restorable = _restorable(adapter, "to replay native actions from a recorded state")
    restorable.set_sim_state(np.asarray(request.state))
    actions = np.asarray(request.actions, dtype=np.float64)
    expected = None if request.expected is None else np.asarray(request.expected, dtype=np.float64)
    success_step, error = None, 0.0 if expected is not None else None
    info = StepInfo(success=False)
    for index, action in enumerate(actions):
        info = restorable.apply_native(action)
        if info.success and success_step is None:
            success_step = index + 1
        if expected is not None and index + 1 < len(expected):
            now = np.asarray(restorable.sim_state(), dtype=np.float64)
            error = max(error or 0.0, float(np.max(np.abs(now - expected[index + 1]))))
    return protocol.NativeReplayReply(len(actions), success_step, bool(info.success), error)
