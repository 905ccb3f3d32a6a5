"""A session's videos: at most one recording at a time, each listed with its camera from its start.

The worker films (`protocol.StartRecording`: frames go to an ffmpeg encoder as `step` runs); this
keeps the session's side: where each video goes (``videos/try-N-tK.mp4``, ``-2``, ``-3``... when
repeated), which camera filmed it, and the request that starts or stops one. A video is listed
the moment it starts, so that even a server killed mid-recording leaves it findable in meta.json.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from faea.server import protocol
from faea.server.worker import wait_for_exit

RECORD_FPS_TARGET = 30.0
MAX_RECORDED_FRAMES = 3000  # per recording: 100 s at 30 fps; frames stream to disk, this bounds the file


def frame_every(control_hz: float) -> int:
    """Film every n-th control step, for about `RECORD_FPS_TARGET` frames a second."""
    return max(1, round(control_hz / RECORD_FPS_TARGET))


class Recordings:
    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        self.running: protocol.RecordingStarted | None = None
        self._cameras: dict[str, str] = {}  # path -> the camera that filmed it, in start order

    def start_request(
        self, try_index: int, step: int, camera: str, width: int, height: int, control_hz: float
    ) -> protocol.StartRecording:
        every = frame_every(control_hz)
        path = self._path(try_index, step)
        return protocol.StartRecording(str(path), camera, width, height, every, control_hz / every, MAX_RECORDED_FRAMES)

    def started(self, request: protocol.StartRecording, reply: protocol.RecordingStarted) -> dict[str, Any]:
        self.running = reply
        self._cameras[request.path] = request.camera
        return {"recording": True, "path": request.path, "camera": request.camera, "fps": round(request.fps, 2)}

    def stopping(self) -> bool:
        """Whether a recording was running (it no longer counts as running either way)."""
        was_running, self.running = self.running is not None, None
        return was_running

    async def lost(self) -> None:
        """The simulator died mid-recording: ffmpeg finishes the file once its feeder is gone."""
        if self.running is not None:
            await wait_for_exit(self.running.encoder_pid)
            self.running = None

    def listed(self) -> dict[str, Any]:
        """meta.json's ``videos`` (paths relative to the session folder) and ``video_cameras``."""
        relative = {str(Path(path).relative_to(self.out_dir)): camera for path, camera in self._cameras.items()}
        return {"videos": list(relative), "video_cameras": relative}

    def _path(self, try_index: int, step: int) -> Path:
        folder = self.out_dir / "videos"
        path, n = folder / f"try-{try_index}-t{step}.mp4", 1
        while path.exists() or str(path) in self._cameras:
            n += 1
            path = folder / f"try-{try_index}-t{step}-{n}.mp4"
        return path
