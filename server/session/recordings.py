"""A session's videos: at most one recording at a time, each listed with its camera from its start.

The worker films (`protocol.StartRecording`: frames go to an ffmpeg encoder as `step` runs); this
keeps the session's side: where each video goes (``videos/try-N-tK.mp4``, ``-2``, ``-3``... when
repeated), which camera filmed it, and the request that starts or stops one. A video is listed
the moment it starts, so that even a server killed mid-recording leaves it findable in meta.json.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from faea.server import protocol
from faea.server.session.errors import SessionError
from faea.server.worker.exits import wait_for_exit

MAX_FPS = 30.0  # what a person watches comfortably; faster control rates play slower than real time
MIN_VIDEO_S = 2.0  # a replay of a short try is slowed to last about this long...
MIN_FPS = 10.0  # ...but not below this many frames a second
MAX_RECORDED_FRAMES = 3000  # per recording: 100 s at 30 fps; frames stream to disk, this bounds the file

SimulatorCall = Callable[[protocol.Request], Awaitable[Any]]  # the session's call to its simulator


@dataclass(frozen=True)
class Playback:
    """How a video plays its try: every `every`-th control step a frame, `fps` frames a second. A
    control rate above `MAX_FPS`, or a short try filmed by replay, plays slower than real time, by
    `slowdown` (a 52-step MetaWorld solve at 80 Hz: 3.08x, about 2 s instead of 0.65 s); the file's
    metadata says so."""

    every: int
    fps: float
    control_hz: float

    @property
    def steps_per_s(self) -> float:
        return self.every * self.fps

    @property
    def slowdown(self) -> float:
        return round(self.control_hz / self.steps_per_s, 2)

    def note(self) -> str:
        """The video's ``comment`` metadata: how it relates to the simulation's time."""
        pace = "real time" if self.slowdown <= 1.0 else f"{self.slowdown:g}x slower than real time"
        frames = "every control step a frame" if self.every == 1 else f"every {self.every}th control step a frame"
        return f"faea: {frames}, {self.control_hz:g} Hz control at {self.fps:g} fps: {pace}"

    def describe(self) -> dict[str, float]:
        """meta.json's ``video_playback`` entry: control steps per second of video, and the slow-down."""
        return {"steps_per_s": round(self.steps_per_s, 3), "slowdown": self.slowdown, "fps": round(self.fps, 3)}


def playback(control_hz: float, steps: int | None = None) -> Playback:
    """Every control step a frame, at the control rate up to `MAX_FPS`. With the try's `steps` known (a
    replay): a short try is slowed to last `MIN_VIDEO_S` (at `MIN_FPS` at least), and one that would pass
    `MAX_RECORDED_FRAMES` frames keeps every n-th step instead."""
    every = max(1, -(-steps // MAX_RECORDED_FRAMES)) if steps else 1
    fps = min(MAX_FPS, control_hz / every)
    if steps:
        fps = min(fps, max(MIN_FPS, steps / every / MIN_VIDEO_S))
    return Playback(every, round(fps, 3), control_hz)


class Recordings:
    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        self.running: protocol.RecordingStarted | None = None
        self._cameras: dict[str, str] = {}  # path -> the camera that filmed it, in start order
        self._playback: dict[str, Playback] = {}  # path -> how it plays
        self._planned: dict[str, Playback] = {}  # a recording asked for, not yet started

    def _start_request(
        self, try_index: int, step: int, camera: str, width: int, height: int, control_hz: float
    ) -> protocol.StartRecording:
        pace = playback(control_hz)
        path = self._path(try_index, step)
        self._planned[str(path)] = pace
        return protocol.StartRecording(
            str(path), camera, width, height, pace.every, pace.fps, MAX_RECORDED_FRAMES, note=pace.note()
        )

    def _started(self, request: protocol.StartRecording, reply: protocol.RecordingStarted) -> dict[str, Any]:
        self.running = reply
        self._cameras[request.path] = request.camera
        self._playback[request.path] = self._planned.pop(request.path)
        return {"recording": True, "path": request.path, "camera": request.camera, "fps": round(request.fps, 2)}

    async def start(
        self, call: SimulatorCall, try_index: int, step: int, camera: str, width: int, height: int, control_hz: float
    ) -> dict[str, Any]:
        """Start filming try `try_index` from control step `step` (the `record` tool's start)."""
        if self.running is not None:
            raise SessionError(
                f"a recording is already running ({self.running.path}); call record with action='stop' first"
            )
        request = self._start_request(try_index, step, camera, width, height, control_hz)
        return self._started(request, await call(request))

    async def stop(self, call: SimulatorCall) -> dict[str, Any]:
        """Stop the running recording (the `record` tool's stop); it no longer runs even if the call fails."""
        if self.running is None:
            raise SessionError("no recording is running; call record with action='start' first")
        self.running = None
        stopped: protocol.RecordingStopped = await call(protocol.StopRecording())
        result: dict[str, Any] = {"recording": False, "path": stopped.path, "frames": stopped.frames}
        if stopped.truncated:
            result["note"] = f"the recording reached its cap of {MAX_RECORDED_FRAMES} frames; later steps are not in it"
        return result

    async def stop_running(self, call: SimulatorCall, simulator_alive: bool) -> None:
        """Stop the running recording, if any (at a reset, a task switch, the session's end)."""
        if self.running is not None and simulator_alive:
            await self.stop(call)
        self.running = None

    async def lost(self) -> None:
        """The simulator died mid-recording: ffmpeg finishes the file once its feeder is gone."""
        if self.running is not None:
            await wait_for_exit(self.running.encoder_pid)
            self.running = None

    def listed(self) -> dict[str, Any]:
        """meta.json's ``videos`` (paths relative to the session folder), ``video_cameras`` and
        ``video_playback`` (`Playback.describe`: control steps a second of video, and the slow-down)."""
        relative = {str(Path(path).relative_to(self.out_dir)): camera for path, camera in self._cameras.items()}
        paces = {str(Path(p).relative_to(self.out_dir)): pace.describe() for p, pace in self._playback.items()}
        return {"videos": list(relative), "video_cameras": relative, "video_playback": paces}

    def _path(self, try_index: int, step: int) -> Path:
        folder = self.out_dir / "videos"
        path, n = folder / f"try-{try_index}-t{step}.mp4", 1
        while path.exists() or str(path) in self._cameras:
            n += 1
            path = folder / f"try-{try_index}-t{step}-{n}.mp4"
        return path
