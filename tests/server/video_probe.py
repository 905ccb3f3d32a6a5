"""Read a video's stream parameters with the ffmpeg that imageio-ffmpeg ships (it has no ffprobe)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path


def probe(path: Path) -> dict[str, object]:
    """Codec, pixel format, size, frame rate, ``comment`` metadata (None without one) and frame count."""
    import imageio_ffmpeg

    ffmpeg = imageio_ffmpeg.get_ffmpeg_exe()
    done = subprocess.run([ffmpeg, "-hide_banner", "-i", str(path)], capture_output=True, text=True)
    match = re.search(r"Video: (\w+).*?, (\w+)\(?.*?, (\d+)x(\d+)", done.stderr)
    assert match, done.stderr
    fps = re.search(r", ([\d.]+) fps", done.stderr)
    comment = re.search(r"^\s*comment\s*: (.*)$", done.stderr, re.M)
    counted = subprocess.run(
        [ffmpeg, "-hide_banner", "-i", str(path), "-map", "0:v:0", "-c", "copy", "-f", "null", "-"],
        capture_output=True,
        text=True,
    )
    frames = re.findall(r"frame=\s*(\d+)", counted.stderr)
    return {
        "codec": match[1],
        "pix_fmt": match[2],
        "width": int(match[3]),
        "height": int(match[4]),
        "fps": float(fps[1]) if fps else None,
        "comment": comment[1].strip() if comment else None,
        "frames": int(frames[-1]) if frames else None,
    }
