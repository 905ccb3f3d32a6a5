"""LeRobotDataset v3 export: faea's side (features, staging, the writer process).

The dataset is written by the lerobot library itself (`LeRobotDataset.create`, `add_frame`,
`save_episode`, `finalize`) in `export/lerobot_writer.py`, run by the LeRobot environment's
Python: lerobot 0.4.4 needs torch < 2.11 with its matching torchvision, faea's environment has
torch 2.13 (see docs/data.md). Each traced episode is staged as one .npz of exactly the frames
the writer adds, then handed over; at most one staged episode waits at a time.

LIBERO episodes are written in the community LIBERO layout that lerobot trains SmolVLA and π0 on
(`faea.export.lerobot_libero`), so that they merge with those datasets. Other benchmarks get faea's
general layout. Features (per frame, at ``fps``): ``observation.images.image``, ``.image2``, ...
(the chosen cameras in order: LeRobot's LIBERO port's names, the scene camera then the wrist
camera), ``observation.state`` (hand position m, hand rotation vector rad, gripper reading),
``observation.environment_state`` (the named privileged state, when every exported run is of one
task), ``action`` (native), ``abstract_action`` (target m, orientation deg, gripper),
``next.reward``, ``next.success``, ``next.done``, and the language instruction as the frame's task.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import anyio
import numpy as np
from anyio.abc import Process

from faea.contract.errors import FaeaError, UnavailableError
from faea.contract.rotations import quat_to_matrix, rotation_vector
from faea.export import lerobot_gym, lerobot_libero
from faea.export.trace import EpisodeTrace
from faea.server.files import write_json

WRITER = Path(__file__).with_name("lerobot_writer.py")
ROBOT_TYPES = {"metaworld": "sawyer", "libero": "panda", "robosuite": "panda", "maniskill": "panda", "fake": "point"}


class LeRobotUnavailableError(UnavailableError):
    """The LeRobot environment is not installed."""


def lerobot_python() -> Path:
    """The LeRobot environment's Python: $FAEA_LEROBOT_PYTHON, else `.venv-lerobot` beside faea's venv."""
    chosen = os.environ.get("FAEA_LEROBOT_PYTHON")
    python = Path(chosen) if chosen else Path(sys.prefix).parent / ".venv-lerobot" / "bin" / "python"
    if not python.exists():
        raise LeRobotUnavailableError(
            f"the LeRobot export runs in its own environment, and {python} does not exist: run `make install-lerobot` "
            "(lerobot 0.4.4 with torch 2.10: about 8.3 GB and a few minutes; see docs/data.md), or set "
            "FAEA_LEROBOT_PYTHON to a Python that has lerobot 0.4.x; --format hdf5 needs no extra environment"
        )
    return python


def image_key(index: int) -> str:
    return "observation.images.image" + ("" if index == 0 else str(index + 1))


def frame_indices(steps: int, every: int) -> np.ndarray:
    return np.arange(0, steps, every)


def features(trace: EpisodeTrace, with_environment: bool, layout: str = "default") -> dict[str, Any]:
    """The dataset's features, from its first episode."""
    if layout == "gym":
        return lerobot_gym.features(trace)
    if trace.episode["benchmark"] == "libero":
        return lerobot_libero.features(trace)
    spec: dict[str, Any] = {}
    for index, (camera, frames) in enumerate(trace.images.items()):
        spec[image_key(index)] = {
            "dtype": "video",
            "shape": list(frames.shape[1:]),
            "names": ["height", "width", "channels"],
            "camera": camera,
        }
    spec["observation.state"] = {
        "dtype": "float32",
        "shape": [7],
        "names": ["x", "y", "z", "rx", "ry", "rz", "gripper"],
    }
    if with_environment:
        spec["observation.environment_state"] = {
            "dtype": "float32",
            "shape": [len(trace.state_names)],
            "names": trace.state_names,
        }
    spec["action"] = {"dtype": "float32", "shape": [trace.native.shape[1]], "names": None}
    spec["abstract_action"] = {
        "dtype": "float32",
        "shape": [7],
        "names": ["x", "y", "z", "roll", "pitch", "yaw", "gripper"],
    }
    if trace.reward is not None:
        spec["next.reward"] = {"dtype": "float32", "shape": [1], "names": None}
    spec["next.success"] = {"dtype": "bool", "shape": [1], "names": None}
    spec["next.done"] = {"dtype": "bool", "shape": [1], "names": None}
    return spec


def frames_of(trace: EpisodeTrace, spec: dict[str, Any], every: int, layout: str = "default") -> dict[str, np.ndarray]:
    """Exactly the arrays the writer adds, frame by frame (frame t: control step t * every)."""
    keep = frame_indices(trace.steps, every)
    if layout == "gym":
        return {**lerobot_gym.frames(trace, spec, keep), **outcomes(trace, spec, keep, every)}
    if trace.episode["benchmark"] == "libero":
        return lerobot_libero.frames(trace, keep)
    rotation = np.array([rotation_vector(quat_to_matrix(q)) for q in trace.hand_quat])
    arrays: dict[str, np.ndarray] = {}
    for index, frames in enumerate(trace.images.values()):
        arrays[image_key(index)] = frames[keep]
    arrays["observation.state"] = np.column_stack([trace.hand_pos, rotation, trace.gripper])[keep].astype(np.float32)
    if "observation.environment_state" in spec:
        arrays["observation.environment_state"] = trace.state[keep].astype(np.float32)
    arrays["action"] = trace.native[keep].astype(np.float32)
    arrays["abstract_action"] = trace.action[keep].astype(np.float32)
    return {**arrays, **outcomes(trace, spec, keep, every)}


def outcomes(trace: EpisodeTrace, spec: dict[str, Any], keep: np.ndarray, every: int) -> dict[str, np.ndarray]:
    """``next.reward``, ``next.success`` and ``next.done``: each frame's, over its whole window of
    `every` control steps."""
    arrays: dict[str, np.ndarray] = {}
    window_end = np.minimum(keep + every, trace.steps) - 1
    if "next.reward" in spec and trace.reward is not None:
        arrays["next.reward"] = trace.reward[window_end].astype(np.float32)[:, None]
    success = np.array([trace.success[a : b + 1].any() for a, b in zip(keep, window_end, strict=True)])
    arrays["next.success"] = success[:, None]
    done = np.zeros((len(keep), 1), dtype=bool)
    done[-1] = True
    arrays["next.done"] = done
    return arrays


@dataclass
class LeRobotSink:
    """One LeRobot dataset being written: the writer process starts with the first episode."""

    root: Path
    benchmark: str
    fps: int
    every: int
    with_environment: bool
    log: Any = None  # a file for what the writer and its libraries print (default: our stderr)
    layout: str = "default"  # or "gym" (`faea.export.lerobot_gym`: one task per dataset)
    repo_id: str = ""  # default: faea/<benchmark>
    spec: dict[str, Any] = field(default_factory=dict)
    episodes: list[dict[str, Any]] = field(default_factory=list)
    _process: Process | None = None
    _lines: list[str] = field(default_factory=list)
    _buffer: str = ""
    _pending: tuple[int, int, Path] | None = None

    @property
    def staging(self) -> Path:
        return self.root.parent / f".{self.root.name}.staging"

    async def _start(self, trace: EpisodeTrace) -> None:
        if self.root.exists():
            raise FaeaError(f"{self.root} already exists; LeRobot writes a new dataset: choose another --out")
        self.spec = features(trace, self.with_environment, self.layout)
        self.staging.mkdir(parents=True, exist_ok=True)
        job = {
            "repo_id": self.repo_id or f"faea/{self.benchmark}",
            "root": str(self.root),
            "fps": self.fps,
            "robot_type": ROBOT_TYPES.get(self.benchmark, self.benchmark),
            "features": {k: {kk: vv for kk, vv in v.items() if kk != "camera"} for k, v in self.spec.items()},
        }
        write_json(self.staging / "spec.json", job, indent=None)
        self._process = await anyio.open_process(
            [str(lerobot_python()), str(WRITER), "write", str(self.staging / "spec.json")], stderr=self.log
        )

    async def add(self, trace: EpisodeTrace, provenance: dict[str, Any]) -> None:
        """Stage the episode and hand it to the writer; the writer saves it while the next episode
        is traced (its reply is awaited before the next hand-over, so one staged file waits at most)."""
        if self._process is None:
            await self._start(trace)
        await self._settle_pending()
        arrays = frames_of(trace, self.spec, self.every, self.layout)
        index = len(self.episodes)
        staged = self.staging / f"episode-{index:06d}.npz"
        frames = len(arrays["action"])
        np.savez(staged, task=np.array(trace.head.instruction), frames=np.array(frames), **arrays)
        await self._send(f"{staged}\n")
        self._pending = (index, frames, staged)
        self.episodes.append({"episode_index": index, "frames": frames, **provenance})

    async def _settle_pending(self) -> None:
        if self._pending is None:
            return
        index, frames, staged = self._pending
        self._pending = None
        reply = await self._line()
        staged.unlink(missing_ok=True)
        if reply != f"saved {index} {frames}":
            raise FaeaError(f"the LeRobot writer did not save episode {index} (it said {reply!r}); see export.log")

    async def _send(self, text: str) -> None:
        assert self._process is not None and self._process.stdin is not None
        await self._process.stdin.send(text.encode())

    async def _line(self) -> str:
        assert self._process is not None and self._process.stdout is not None
        while "\n" not in self._buffer:
            try:
                self._buffer += (await self._process.stdout.receive()).decode()
            except anyio.EndOfStream:
                code = await self._process.wait()
                raise FaeaError(
                    f"the LeRobot writer stopped (exit status {code}); its output is in export.log"
                ) from None
        line, self._buffer = self._buffer.split("\n", 1)
        return line.strip()

    async def close(self, provenance: dict[str, Any]) -> Path | None:
        """Finalize the dataset and add faea's provenance file; None when nothing was written."""
        if self._process is None:
            return None
        assert self._process.stdin is not None
        await self._settle_pending()
        await self._process.stdin.aclose()
        done = await self._line()
        code = await self._process.wait()
        shutil.rmtree(self.staging, ignore_errors=True)
        if done != "done" or code != 0:
            raise FaeaError(f"the LeRobot writer failed to finalize {self.root} (exit status {code})")
        cameras = {key: value["camera"] for key, value in self.spec.items() if "camera" in value}
        record = {
            **provenance,
            "fps": self.fps,
            "control_steps_per_frame": self.every,
            "cameras": cameras,
            "episodes": self.episodes,
        }
        write_json(self.root / "meta" / "faea_provenance.json", record)
        return self.root

    async def abort(self) -> None:
        if self._process is not None:
            with contextlib.suppress(ProcessLookupError):
                self._process.kill()
            await self._process.wait()
        shutil.rmtree(self.staging, ignore_errors=True)


async def merge(out: Path, roots: list[Path]) -> None:
    """Merge LeRobot datasets with lerobot's own `aggregate_datasets` (in the LeRobot environment)."""
    command = [str(lerobot_python()), str(WRITER), "merge", str(out), *map(str, roots)]
    done = await anyio.run_process(command, check=False)
    if done.returncode != 0:
        raise FaeaError(f"lerobot could not merge {', '.join(map(str, roots))}: {done.stderr.decode()[-3000:]}")


async def inspect(root: Path) -> dict[str, Any]:
    """Load a written dataset with LeRobotDataset (in the LeRobot environment) and summarize it."""
    done = await anyio.run_process([str(lerobot_python()), str(WRITER), "inspect", str(root)], check=False)
    if done.returncode != 0:
        raise FaeaError(f"LeRobotDataset could not load {root}: {done.stderr.decode()[-2000:]}")
    return json.loads(done.stdout.decode().strip().splitlines()[-1])
