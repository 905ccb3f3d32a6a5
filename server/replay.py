"""Re-run a saved episode in a fresh simulator and say whether success reproduces.

This is the independent check of any success claim: it uses only episode.json and the
benchmark, none of the session that produced it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from faea.adapters.base import Action
from faea.adapters.registry import get_benchmark
from faea.server.session import EPISODE_FORMAT, RECORD_FPS_TARGET
from faea.server.video import VideoWriter

VIDEO_SIZE = (224, 224)


class EpisodeFormatError(ValueError):
    pass


def load_episode(path: Path) -> dict[str, Any]:
    try:
        episode = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise EpisodeFormatError(f"{path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise EpisodeFormatError(f"{path}: not JSON ({exc})") from None
    if episode.get("format") != EPISODE_FORMAT:
        raise EpisodeFormatError(
            f"{path}: not a faea episode (format {episode.get('format')!r}, expected {EPISODE_FORMAT!r})"
        )
    return episode


def replay(episode: dict[str, Any], video: Path | None = None, camera: str | None = None) -> dict[str, Any]:
    """Run the episode's actions control step by control step; report where success first held.

    With `video`, the replay is filmed (H.264) from `camera` (default: the adapter's first).
    """
    adapter = get_benchmark(episode["benchmark"]).make(episode["task"])
    writer = None
    try:
        adapter.reset(int(episode["seed"]))
        if video is not None:
            camera = camera or adapter.cameras[0]
            every = max(1, round(adapter.action_spec.control_hz / RECORD_FPS_TARGET))
            writer = VideoWriter(video, *VIDEO_SIZE, fps=adapter.action_spec.control_hz / every)
            writer.add(adapter.render(camera, *VIDEO_SIZE))
        steps = 0
        success_step = None
        for entry in episode["actions"]:
            target = np.clip(np.asarray(entry["target"], dtype=np.float64), *_bounds(adapter))
            action = Action(position=tuple(float(v) for v in target[:3]), gripper=float(entry["gripper"]))
            for _ in range(int(entry["steps"])):
                info = adapter.apply(action)
                steps += 1
                if info.success and success_step is None:
                    success_step = steps
                if writer is not None and steps % every == 0:
                    writer.add(adapter.render(camera, *VIDEO_SIZE))
        return {
            "benchmark": episode["benchmark"],
            "task": episode["task"],
            "seed": episode["seed"],
            "steps": steps,
            "success": success_step is not None,
            "success_step": success_step,
            "recorded_success_step": episode.get("steps"),
            "final_success": bool(adapter.success()),
        }
    finally:
        if writer is not None:
            writer.close()
        adapter.close()


def _bounds(adapter: Any) -> tuple[np.ndarray, np.ndarray]:
    spec = adapter.action_spec
    return np.asarray(spec.position_low), np.asarray(spec.position_high)
