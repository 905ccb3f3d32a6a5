"""Read a video's stream parameters with the ffmpeg that imageio-ffmpeg ships (it has no ffprobe)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path


def probe(path: Path) -> dict[str, object]:
    import imageio_ffmpeg

    done = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True
    )
    match = re.search(r"Video: (\w+).*?, (\w+)\(?.*?, (\d+)x(\d+)", done.stderr)
    assert match, done.stderr
    return {"codec": match[1], "pix_fmt": match[2], "width": int(match[3]), "height": int(match[4])}
