"""The worker child's side: one adapter, its running try, and its recording.

`Simulation.handle` answers each request of `faea.server.protocol` by running the adapter through
`faea.adapters.driver`, the same code replay and export use. Recording happens here, next to the
simulator: a filmed segment streams its frames into ffmpeg as it runs.

Also here, next to the simulator, because they see every control step: the safety supervisor
(`Start.safety`), the history of past states that latency needs (`Start.latency`: kept only
when asked for), and vision mode's state and scene (`faea.server.observation`).

A warm worker serves one session after another (`Simulation.start` with the previous simulation):
the same task with the same settings (every `Start` field but the log and the episode limit) on an
adapter whose `clean_reset` holds is reset, not rebuilt, unless a request failed in it; anything
else is closed and built anew. A handed-on simulation drops its session's own state (recording,
latency history, trace: `Simulation.renew`), and every session and every replay begins with a
`Reset`, so no state of one session reaches the next (tests/server/test_pool.py checks it bit for
bit against a cold worker).
"""

from __future__ import annotations

import gc
import os
from collections import deque
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from faea.adapters import driver
from faea.adapters.base import Adapter, FixedScenes, StepInfo
from faea.adapters.registry import get_benchmark
from faea.adapters.safety import Supervisor
from faea.adapters.sensing import DepthCameras, contact_sensing, depth_cameras
from faea.server import protocol
from faea.server.child.state_digest import state_digest
from faea.server.child.tracing import Tracer, replay_native
from faea.server.child.video import Recording, VideoWriter
from faea.server.child.views import camera_view
from faea.server.images import encode_png
from faea.server.observation import vision_scene, vision_state


class Simulation:
    def __init__(self, adapter: Adapter, start: protocol.Start | None = None, builds: int = 1) -> None:
        self.adapter = adapter
        self.config = start or protocol.Start("", adapter.task.id)  # what this simulator was built for
        self.builds = builds  # simulators this process has built, this one included
        self.steps = 0  # control steps since the last reset (sets the recording phase)
        self.reused = False
        self.spoiled = False  # a request failed in this simulator: never hand it to another session
        self._recording: Recording | None = None
        # The states of the last `latency` control steps and the current one, only with latency (and
        # not in vision mode, whose state holds nothing perceived to delay).
        keep = self.config.latency if self.config.observation == "state" else 0
        self._history: deque[dict[str, Any]] | None = deque(maxlen=keep + 1) if keep else None
        self._tracer: Tracer | None = None
        self._stop: driver.StopCheck | None = None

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
        adapter = benchmark.make(request.task, max_episode_steps=request.max_episode_steps)
        try:  # a missing capability is refused now, in words, not at the first step
            if request.observation == "vision":
                depth_cameras(adapter, request.benchmark)
            if request.safety is not None and request.safety.needs_contacts:
                contact_sensing(adapter, request.benchmark)
        except Exception:
            adapter.close()
            raise
        return cls(adapter, request, builds)

    def can_serve(self, request: protocol.Start) -> bool:
        # Every field of Start but the log and the limit (compared below) must match: a field a
        # later Start carries describes the simulator (observation, latency, safety...), so a new
        # one differs by default.
        def settings(start: protocol.Start) -> protocol.Start:
            return replace(start, log_path=None, max_episode_steps=None)

        return (
            settings(self.config) == settings(request)
            and self._limit_matches(request.max_episode_steps)
            and self.adapter.clean_reset
            and not self.spoiled
        )

    def _limit_matches(self, wanted: int | None) -> bool:
        """Whether this simulator has the episode limit `wanted` asks for (None: the benchmark's own)."""
        built = self.config.max_episode_steps
        if wanted == built:
            return True
        # A replay names the limit its episode ran under; a session built with None has that limit.
        return built is None and wanted == self.adapter.action_spec.max_episode_steps

    def renew(self) -> None:
        """Hand this simulator to the next session: drop everything the last one left here (its
        recording, its latency history, its trace); the next session's first request is a Reset."""
        self._stop_recording(None)
        self.steps = 0
        if self._history is not None:
            self._history.clear()
        self._tracer = None
        self.reused = True

    def info(self) -> protocol.WorkerInfo:
        adapter = self.adapter
        depth = isinstance(adapter, DepthCameras)
        return protocol.WorkerInfo(
            adapter.task,
            adapter.action_spec,
            tuple(adapter.cameras),
            os.getpid(),
            depth_cameras=depth,
            reused=self.reused,
            builds=self.builds,
            state_layout=self.state_layout(),
            scene_count=adapter.scene_count if isinstance(adapter, FixedScenes) else None,
        )

    def state_layout(self) -> tuple[tuple[str, int], ...]:
        """The state's numeric fields (numbers, booleans, vectors) and their sizes; names lists are left out."""
        layout = []
        for name, value in self._state().items():
            numbers = np.asarray(value)
            if numbers.dtype.kind in "biuf":
                layout.append((name, int(numbers.size)))
        return tuple(layout)

    def handle(self, request: protocol.Request, stop: driver.StopCheck | None = None) -> Any:
        """Answer one request; `stop` says when a running `Step` was cancelled (checked per control step)."""
        self._stop = stop
        handlers: dict[type, Any] = {
            protocol.Reset: self._reset,
            protocol.Observe: self._observe,
            protocol.Step: self._step,
            protocol.Replay: self._replay,
            protocol.CheckSuccess: self._check_success,
            protocol.Render: self._render,
            protocol.View: self._view,
            protocol.StartRecording: self._start_recording,
            protocol.StopRecording: self._stop_recording,
            protocol.TraceStart: self._trace_start,
            protocol.TraceNext: self._trace_next,
            protocol.ReplayNative: self._replay_native,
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
        state = driver.observed_state(self.adapter)
        if self._history is not None:
            self._history.clear()
            self._history.append(state)
        scene = self.adapter.scene()
        if self.config.observation == "vision":
            state, scene = vision_state(self.adapter, state), vision_scene(scene)
        digest, of = state_digest(self.adapter)
        return protocol.ResetReply(state, scene, settle_steps, digest, of)

    def _observe(self, _: protocol.Observe) -> protocol.StateReply:
        return protocol.StateReply(self._state(), self._delayed())

    def _state(self) -> dict[str, Any]:
        state = driver.observed_state(self.adapter)
        return vision_state(self.adapter, state) if self.config.observation == "vision" else state

    def _delayed(self) -> dict[str, Any] | None:
        """The state `latency` control steps ago (the reset's, early in a try)."""
        return self._history[0] if self._history else None

    def _step(self, request: protocol.Step) -> protocol.StepReply:
        recording = self._recording
        filmed_before = recording.writer.frames if recording else 0
        limits = self.config.safety
        supervisor = Supervisor(self.adapter, limits, self.config.benchmark) if limits and limits.active else None
        results = driver.run_segments(
            self.adapter,
            request.segments,
            reach_radius=request.reach_radius,
            steps_left=request.steps_left,
            on_step=self._after_step,
            supervisor=supervisor,
            stop=self._stop,
        )
        return protocol.StepReply(
            segments=results,
            success=bool(self.adapter.success()),
            state=self._state(),
            recorded_frames=(recording.writer.frames - filmed_before) if recording else 0,
            delayed=self._delayed(),
            safety_peaks=dict(supervisor.peaks) if supervisor else {},
            state_digest=state_digest(self.adapter)[0],
        )

    def _replay(self, request: protocol.Replay) -> protocol.ReplayReply:
        steps, success_step = 0, None
        for segment in request.segments:
            ran = driver.run_segment(self.adapter, segment, detect_stall=False, on_step=self._after_step)
            if ran.success_at is not None and success_step is None:
                success_step = steps + ran.success_at
            steps += ran.steps
        digest = state_digest(self.adapter)[0]
        return protocol.ReplayReply(steps, success_step, bool(self.adapter.success()), digest, self._state())

    def _check_success(self, _: protocol.CheckSuccess) -> bool:
        return bool(self.adapter.success())

    def _render(self, request: protocol.Render) -> protocol.PngImage:
        image = self.adapter.render(request.camera, request.width, request.height)
        if request.raw:
            return protocol.RawImage(image)
        return protocol.PngImage(encode_png(image), request.width, request.height)

    def live_frame(self, watch: protocol.Watch) -> protocol.Frame:
        """The live view's image (`protocol.Watch`): read from the simulator, which it leaves as it was."""
        assert watch.camera is not None
        image = self.adapter.render(watch.camera, watch.width, watch.height)
        return protocol.Frame(protocol.PngImage(encode_png(image), watch.width, watch.height), self.steps)

    def _view(self, request: protocol.View) -> protocol.ViewReply:
        return camera_view(self.adapter, request, self.config.benchmark)

    def _start_recording(self, request: protocol.StartRecording) -> protocol.RecordingStarted:
        self._stop_recording(None)
        writer = VideoWriter(Path(request.path), request.width, request.height, fps=request.fps, comment=request.note)
        self._recording = Recording(writer, request.camera, request.every, request.max_frames)
        writer.add(self.adapter.render(request.camera, request.width, request.height))
        return protocol.RecordingStarted(request.path, writer.pid)

    def _trace_start(self, request: protocol.TraceStart) -> protocol.TraceHead:
        self._stop_recording(None)
        self._tracer = None
        tracer = Tracer(self.adapter, request)
        head = tracer.start()
        self._tracer = tracer
        self.steps = 0
        return head

    def _trace_next(self, request: protocol.TraceNext) -> protocol.TraceChunk:
        if self._tracer is None or self._tracer.finished:
            raise RuntimeError("TraceNext without a running trace (send TraceStart first)")
        return self._tracer.next(max(1, request.max_steps))

    def _replay_native(self, request: protocol.ReplayNative) -> protocol.NativeReplayReply:
        self._tracer = None
        return replay_native(self.adapter, request)

    # --- helpers -------------------------------------------------------------------------------

    def _after_step(self, _: StepInfo) -> None:
        self.steps += 1
        if self._history is not None:
            self._history.append(driver.observed_state(self.adapter))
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
