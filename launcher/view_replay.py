"""Frames of a finished session by deterministic replay: the scene of any try at any step.

`faea view` shows a call's scene from the try's recording when there is one; a try without a
recording is replayed instead: its episode (``episodes/try-N.json``, failed tries too) from the same reset,
control step by control step up to the call's step, in a simulator of its own, then rendered. The
replay goes forward from where the last frame left it, and starts over only to go back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import anyio

from faea.adapters.driver import Segment
from faea.server import protocol
from faea.server.files import RefusedFileError, UnreadableFileError
from faea.server.replay import SECONDS_PER_STEP, START_TIMEOUT_S, segments
from faea.server.session.episode import EpisodeFormatError, load_episode
from faea.server.worker.handle import Worker

FRAME_SIZE = (320, 240)


def episodes_of(server: Path) -> tuple[dict[int, dict[str, Any]], dict[int, str]]:
    """A session folder's tries that replay (try number -> its valid episode), and those whose episode
    file is not a valid episode (try number -> why): those are not replayed."""
    found, unreadable = {}, {}
    for path in sorted((server / "episodes").glob("try-*.json")):
        number = path.stem.removeprefix("try-")
        try:
            episode = load_episode(path)
        except (EpisodeFormatError, RefusedFileError, UnreadableFileError) as exc:
            if number.isdigit():
                unreadable[int(number)] = str(exc).removeprefix(f"{path}: ")
            continue
        found[int(episode.get("try", number))] = episode
    return found, unreadable


def steps_between(run: tuple[Segment, ...], start: int, stop: int) -> tuple[Segment, ...]:
    """The part of `run` (segments of exact lengths) from control step `start` to `stop`."""
    part, position = [], 0
    for segment in run:
        begin, end = max(start, position), min(stop, position + segment.max_steps)
        if end > begin:
            part.append(segment.model_copy(update={"max_steps": end - begin}))
        position += segment.max_steps
    return tuple(part)


class ReplayFrames:
    """One simulator that replays the episodes of a folder's sessions, one frame at a time."""

    def __init__(self) -> None:
        self._worker: Worker | None = None
        self._at: tuple[int, int] | None = None  # (id of the episode, control step) the simulator is at
        self._lock = anyio.Lock()

    async def frame(self, episode: dict[str, Any], t: int, camera: str | None) -> tuple[bytes, int]:
        """The PNG of `episode`'s scene after control step `t` (clamped to the episode), and that step."""
        run = segments(episode)
        t = max(0, min(int(t), sum(s.max_steps for s in run)))
        async with self._lock:
            worker = await self._worker_for(episode)
            at = self._at if self._at is not None and self._at[0] == id(episode) else None
            if at is None or at[1] > t:
                await worker.call(protocol.Reset(int(episode["seed"])), timeout=START_TIMEOUT_S)
                at = (id(episode), 0)
            ahead = steps_between(run, at[1], t)
            if ahead:
                timeout = 60.0 + SECONDS_PER_STEP * (t - at[1])
                await worker.call(protocol.Replay(ahead), timeout=timeout)
            self._at = (id(episode), t)
            assert worker.info is not None
            camera = camera if camera in worker.info.cameras else worker.info.cameras[0]
            image: protocol.PngImage = await worker.call(protocol.Render(camera, *FRAME_SIZE), timeout=60.0)
            return image.data, t

    async def _worker_for(self, episode: dict[str, Any]) -> Worker:
        start = protocol.Start(episode["benchmark"], episode["task"], episode.get("max_episode_steps"))
        worker = self._worker
        if worker is not None and worker.alive and worker.started_with == start:
            return worker
        await self.close()
        self._worker = await Worker.start(start, START_TIMEOUT_S)
        self._at = None
        return self._worker

    async def close(self) -> None:
        worker, self._worker = self._worker, None
        if worker is not None:
            await worker.close()
