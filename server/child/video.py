"""H.264 mp4 recording through the ffmpeg binary that imageio-ffmpeg ships.

OpenCV's wheels only encode mp4v, which browsers do not play; libx264 + yuv420p + faststart
plays everywhere. Frames go straight into ffmpeg's stdin, one at a time (nothing is held in
memory), so a recording cut short by a crash is still a valid file: ffmpeg finishes it when its
input closes, also when the process that fed it died.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class VideoWriter:
    """`comment`: the file's ``comment`` metadata (how the video's time relates to the simulation's)."""

    def __init__(self, path: Path, width: int, height: int, fps: float, comment: str = "") -> None:
        import imageio_ffmpeg

        if width % 2 or height % 2:
            raise ValueError("yuv420p needs even frame sizes")
        self.path = Path(path)
        self.size = (width, height)
        self.frames = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        command = [
            imageio_ffmpeg.get_ffmpeg_exe(),
            *("-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24"),
            *("-s", f"{width}x{height}", "-r", f"{fps:.6g}", "-i", "-", "-an"),
            *("-c:v", "libx264", "-pix_fmt", "yuv420p", "-preset", "veryfast", "-crf", "23"),
            *(("-metadata", f"comment={comment}") if comment else ()),
            *("-movflags", "+faststart", str(self.path)),
        ]
        self._process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
        self.pid = self._process.pid

    def add(self, frame: np.ndarray) -> None:
        if frame.shape != (self.size[1], self.size[0], 3):
            raise ValueError(f"frame of shape {frame.shape}, expected {(self.size[1], self.size[0], 3)}")
        assert self._process.stdin is not None
        self._process.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
        self.frames += 1

    def close(self) -> Path:
        if self._process.stdin is not None and not self._process.stdin.closed:
            self._process.stdin.close()
        self._process.wait()
        return self.path


@dataclass
class Recording:
    """A video being written from a running simulation: every `every`-th control step, up to `max_frames`."""

    writer: VideoWriter
    camera: str
    every: int
    max_frames: int
    truncated: bool = False
