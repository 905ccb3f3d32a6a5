"""H.264 mp4 recording through the ffmpeg binary that imageio-ffmpeg ships.

OpenCV's wheels only encode mp4v, which browsers do not play; libx264 + yuv420p + faststart
plays everywhere. Frames go straight into ffmpeg's stdin, so a recording cut short by a crash
is still a valid file once `close()` runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


class VideoWriter:
    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        import imageio_ffmpeg

        if width % 2 or height % 2:
            raise ValueError("yuv420p needs even frame sizes")
        self.path = path
        self.size = (width, height)
        self.frames = 0
        path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = imageio_ffmpeg.write_frames(
            str(path),
            self.size,
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            macro_block_size=2,
            output_params=["-movflags", "+faststart", "-preset", "veryfast", "-crf", "23"],
            ffmpeg_log_level="error",
        )
        self._writer.send(None)  # start the generator (spawns ffmpeg)

    def add(self, frame: np.ndarray) -> None:
        if frame.shape != (self.size[1], self.size[0], 3):
            raise ValueError(f"frame of shape {frame.shape}, expected {(self.size[1], self.size[0], 3)}")
        self._writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
        self.frames += 1

    def close(self) -> Path:
        self._writer.close()
        return self.path
