"""The worker child's side: one adapter, its running try, and its recording.

`Simulation.handle` answers each request of `faea.server.protocol` by running the adapter through
`faea.adapters.driver`, the same code replay and export use. Recording happens here, next to the
simulator: a filmed segment streams its frames into ffmpeg as it runs.

A warm worker serves one session after another (`Simulation.start` with the previous simulation):
the same task on an adapter whose `clean_reset` holds is reset, not rebuilt, unless a request
failed in it; anything else is closed and built anew. Every session and every replay begins with
a `Reset`, so no state of one session reaches the next (tests/server/test_pool.py checks it bit
for bit against a cold worker).
"""

from __future__ import annotations

import gc
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from faea.adapters import driver
from faea.adapters.base import Adapter, StepInfo
from faea.adapters.registry import get_benchmark
from faea.server import protocol
from faea.server.images import encode_png
from faea.server.video import VideoWriter


@dataclass
class _Recording:
    writer: VideoWriter
    camera: str
    every: int
    max_frames: int
    truncated: bool = False


class Simulation:
    def __init__(self, adapter: Adapter, built_with: protocol.Start, builds: int = 1) -> None:
        self.adapter = adapter
        self.built_with = built_with
        self.builds = builds  # simulators this process has built, this one included
        self.steps = 0  # control steps since the last reset (sets the recording phase)
        self.reused = False
        self.spoiled = False  # a request failed in this simulator: never hand it to another session
        self._recording: _Recording | None = None

    @classmethod
    def start(cls, request: protocol.Start, previous: Simulation | None = None) -> Simulation:
        """The simulator for `request`: `previous`, when a reset makes it as good as new, or a new one."""
        builds = 1
        if previous is not None:
            if previous.can_serve(request):
                previous.renew()
                return previous
            builds += previous.builds
            previous.close()
            del previous
            gc.collect()  # simulators hold reference cycles: free the old one before building the next
        benchmark = get_benchmark(request.benchmark)
        return cls(benchmark.make(request.task, max_episode_steps=request.max_episode_steps), request, builds)

    def can_serve(self, request: protocol.Start) -> bool:
        # Every field of Start but the log and the limit (compared below) must match: a field a
        # later Start carries describes the simulator, so a new one differs by default.
        def settings(start: protocol.Start) -> protocol.Start:
            return replace(start, log_path=None, max_episode_steps=None)

        return (
            settings(self.built_with) == settings(request)
            and self._limit_matches(request.max_episode_steps)
            and self.adapter.clean_reset
            and not self.spoiled
        )

    def _limit_matches(self, wanted: int | None) -> bool:
        """Whether this simulator has the episode limit `wanted` asks for (None: the benchmark's own)."""
        built = self.built_with.max_episode_steps
        if wanted == built:
            return True
        # A replay names the limit its episode ran under; a session built with None has that limit.
        return built is None and wanted == self.adapter.action_spec.max_episode_steps

    def renew(self) -> None:
        """Hand this simulator to the next session; its first request is always a Reset."""
        self._stop_recording(None)
        self.steps = 0
        self.reused = True

    def info(self) -> protocol.WorkerInfo:
        adapter = self.adapter
        return protocol.WorkerInfo(
            adapter.task, adapter.action_spec, tuple(adapter.cameras), os.getpid(), self.reused, self.builds
        )

    def handle(self, request: protocol.Request) -> Any:
        handlers: dict[type, Any] = {
            protocol.Reset: self._reset,
            protocol.Observe: self._observe,
            protocol.Step: self._step,
            protocol.Replay: self._replay,
            protocol.CheckSuccess: self._check_success,
            protocol.Render: self._render,
            protocol.StartRecording: self._start_recording,
            protocol.StopRecording: self._stop_recording,
        }
        handler = handlers.get(type(request))
        if handler is None:
            raise TypeError(f"unknown worker request {type(request).__name__}")
        try:
            return handler(request)
        except Exception:
            self.spoiled = True
            raise

    # --- requests ------------------------------------------------------------------------------

    def _reset(self, request: protocol.Reset) -> protocol.ResetReply:
        self._stop_recording(None)
        settle_steps = driver.reset_settled(self.adapter, request.seed)
        self.steps = 0
        return protocol.ResetReply(driver.observed_state(self.adapter), self.adapter.scene(), settle_steps)

    def _observe(self, _: protocol.Observe) -> dict[str, Any]:
        return driver.observed_state(self.adapter)

    def _step(self, request: protocol.Step) -> protocol.StepReply:
        recording = self._recording
        filmed_before = recording.writer.frames if recording else 0
        results = driver.run_segments(
            self.adapter,
            request.segments,
            reach_radius=request.reach_radius,
            steps_left=request.steps_left,
            on_step=self._after_step,
        )
        return protocol.StepReply(
            segments=results,
            success=bool(self.adapter.success()),
            state=driver.observed_state(self.adapter),
            recorded_frames=(recording.writer.frames - filmed_before) if recording else 0,
        )

    def _replay(self, request: protocol.Replay) -> protocol.ReplayReply:
        steps, success_step = 0, None
        for segment in request.segments:
            ran = driver.run_segment(self.adapter, segment, detect_stall=False, on_step=self._after_step)
            if ran.success_at is not None and success_step is None:
                success_step = steps + ran.success_at
            steps += ran.steps
        return protocol.ReplayReply(steps, success_step, bool(self.adapter.success()))

    def _check_success(self, _: protocol.CheckSuccess) -> bool:
        return bool(self.adapter.success())

    def _render(self, request: protocol.Render) -> protocol.PngImage:
        image = self.adapter.render(request.camera, request.width, request.height)
        return protocol.PngImage(encode_png(image), request.width, request.height)

    def _start_recording(self, request: protocol.StartRecording) -> protocol.RecordingStarted:
        self._stop_recording(None)
        writer = VideoWriter(Path(request.path), request.width, request.height, fps=request.fps)
        self._recording = _Recording(writer, request.camera, request.every, request.max_frames)
        writer.add(self.adapter.render(request.camera, request.width, request.height))
        return protocol.RecordingStarted(request.path, writer.pid)

    # --- helpers -------------------------------------------------------------------------------

    def _after_step(self, _: StepInfo) -> None:
        self.steps += 1
        recording = self._recording
        if recording is None or self.steps % recording.every:
            return
        if recording.writer.frames >= recording.max_frames:
            recording.truncated = True
            return
        width, height = recording.writer.size
        recording.writer.add(self.adapter.render(recording.camera, width, height))

    def _stop_recording(self, _: protocol.StopRecording | None) -> protocol.RecordingStopped:
        recording, self._recording = self._recording, None
        if recording is None:
            return protocol.RecordingStopped(None, 0)
        path = recording.writer.close()
        return protocol.RecordingStopped(str(path), recording.writer.frames, recording.truncated)

    def close(self) -> None:
        self._stop_recording(None)
        self.adapter.close()
