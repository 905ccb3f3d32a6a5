"""One agent session: its simulator worker, its tries, and everything it writes to disk.

The MCP layer (`faea.server.tools`) is a thin shell over this class: it validates argument
types, turns `SessionError` into a `ToolError` the model can read, and logs the call.
Everything a session produces lands in its own folder, written as it happens:

* ``meta.json``: the running summary (success, tries, steps), rewritten after every change;
* ``episode.json``: the actions of the latest successful try (``episodes/try-N.json`` keeps each);
* ``videos/try-N-K.mp4``: recordings;
* ``tool_calls.jsonl``: one line per tool call (written by the tools layer).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import anyio
import numpy as np

from faea.adapters.base import ActionSpec, TaskInfo
from faea.server.video import VideoWriter
from faea.server.worker import StepReply, StepRequest, Worker, WorkerCrashed, WorkerError, WorkerHung

# Without a tolerance, `reached` means within this distance of the target.
REACH_RADIUS = 0.01
RECORD_FPS_TARGET = 30.0
EPISODE_FORMAT = "faea.episode/1"


class SessionError(Exception):
    """A request the session cannot carry out; the message says what to do next."""


@dataclass(frozen=True)
class ServerConfig:
    benchmark: str
    task: str
    seed: int = 0
    out_root: Path = Path("runs")
    allow_task_switch: bool = False
    step_timeout: float = 120.0
    start_timeout: float = 300.0
    agent: str = "unknown"
    max_tries: int | None = None
    session_dir: Path | None = None  # stdio: write the one session here instead of under out_root


@dataclass
class Try:
    index: int
    seed: int
    steps: int = 0
    actions: list[dict[str, Any]] = field(default_factory=list)
    success_step: int | None = None
    spoiled: str | None = None  # why the try cannot continue


@dataclass
class Recording:
    writer: VideoWriter
    camera: str
    every: int


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def write_json(path: Path, payload: dict[str, Any]) -> None:
    """Write atomically: a reader (or a crash) never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(payload, indent=2) + "\n")
    os.replace(tmp, path)


class SimSession:
    def __init__(self, config: ServerConfig, session_id: str, out_dir: Path) -> None:
        self.config = config
        self.id = session_id
        self.out_dir = out_dir
        out_dir.mkdir(parents=True, exist_ok=True)
        self.task_id = config.task
        self.lock = anyio.Lock()  # one tool call at a time per session
        self.last_active = time.monotonic()
        self.tool_calls = 0
        self._worker: Worker | None = None
        self._info: dict[str, Any] | None = None
        self._try: Try | None = None
        self._tries = 0
        self._crashes = 0
        self._first_success: dict[str, Any] | None = None
        self._recording: Recording | None = None
        self._videos: list[str] = []
        self._started_at = _now()
        self.call_log = open(out_dir / "tool_calls.jsonl", "a")  # noqa: SIM115 - closed in close()
        self.write_meta()

    # --- worker lifecycle ----------------------------------------------------------------------

    async def start_worker(self) -> None:
        """Start the simulator if none is running (also used to warm a stdio session up)."""
        if self._worker is not None and self._worker.alive:
            return
        try:
            self._worker = await Worker.start(self.config.benchmark, self.task_id, self.config.start_timeout)
        except WorkerError as exc:
            self._worker = None
            raise SessionError(str(exc)) from None
        self._info = self._worker.info

    @property
    def action_spec(self) -> ActionSpec:
        assert self._info is not None
        return self._info["action_spec"]

    @property
    def cameras(self) -> tuple[str, ...]:
        assert self._info is not None
        return self._info["cameras"]

    @property
    def task(self) -> TaskInfo:
        assert self._info is not None
        return self._info["task"]

    async def _call(self, op: str, *args: Any, timeout: float | None = None) -> Any:
        """Call the worker; a crash or hang loses the simulator (and the try), never the session."""
        worker = self._worker
        if worker is None:
            raise SessionError("no simulator is running: call reset to start one")
        try:
            return await worker.call(op, *args, timeout=timeout or self.config.step_timeout)
        except (WorkerCrashed, WorkerHung) as exc:
            self._crashes += 1
            self._worker = None
            if self._try is not None:
                self._try.spoiled = str(exc)
            self._stop_recording()
            self.write_meta()
            raise SessionError(f"{exc}; this try is lost. Call reset to start a fresh simulator.") from None
        except WorkerError as exc:
            if self._try is not None and op in ("step", "reset"):
                self._try.spoiled = str(exc)
            raise SessionError(f"{exc}; call reset to start a new try.") from None

    # --- tools ---------------------------------------------------------------------------------

    async def reset(self, seed: int | None, task: str | None) -> dict[str, Any]:
        if task is not None and task != self.task_id:
            if not self.config.allow_task_switch:
                raise SessionError(
                    f"this server is fixed to task {self.task_id!r}; it was not started with "
                    f"--allow-task-switch. Call reset without `task`."
                )
            await self._close_worker()
            self.task_id = task
        limit = self.config.max_tries
        if limit is not None and self._tries >= limit:
            raise SessionError(
                f"the try limit of this run ({limit} tries) is reached; no more resets. "
                "Stop here and report the outcome of your tries."
            )
        self._stop_recording()
        await self.start_worker()
        seed = self.config.seed if seed is None else seed
        self._try = None
        state = await self._call("reset", seed)
        self._tries += 1
        self._try = Try(index=self._tries, seed=seed)
        self.write_meta()
        return {
            "try": self._tries,
            "task": self.task_id,
            "instruction": self.task.instruction,
            "seed": seed,
            "action": self.action_spec.describe(),
            "cameras": list(self.cameras),
            "tries_left": None if limit is None else limit - self._tries,
            "state": state,
        }

    def _current_try(self) -> Try:
        if self._try is None:
            raise SessionError("no try is running: call reset first (the server does not reset on its own)")
        if self._try.spoiled:
            raise SessionError(f"this try cannot continue ({self._try.spoiled}); call reset to start a new try")
        return self._try

    def _check_camera(self, camera: str) -> None:
        if camera not in self.cameras:
            raise SessionError(f"unknown camera {camera!r}; valid cameras: {', '.join(self.cameras)}")

    async def get_obs(self, camera: str | None, width: int, height: int) -> tuple[dict[str, Any], np.ndarray | None]:
        current = self._current_try()
        if camera is not None:
            self._check_camera(camera)
        state = await self._call("state")
        observation = {"try": current.index, "t": current.steps, **state}
        image = await self._call("render", camera, width, height) if camera is not None else None
        return observation, image

    async def step(
        self, target: list[float], gripper: float, max_steps: int, tolerance: float | None
    ) -> dict[str, Any]:
        current = self._current_try()
        spec = self.action_spec
        if len(target) != 3:
            raise SessionError(
                f"target has {len(target)} numbers; this simulator takes exactly 3, an absolute "
                f"end-effector position [x, y, z] in metres (orientation is not controllable here)"
            )
        if not all(math.isfinite(v) for v in target):
            raise SessionError(f"target {target} is not finite; give three real numbers in metres")
        if not math.isfinite(gripper):
            raise SessionError("gripper is not finite; give a number in [-1, 1] (-1 open, +1 closed)")
        if tolerance is not None and not math.isfinite(tolerance):
            raise SessionError("tolerance is not finite; give a distance in metres or leave it out")
        requested = np.asarray(target, dtype=np.float64)
        clipped = spec.clip(requested)
        remaining = spec.max_episode_steps - current.steps
        if remaining <= 0:
            raise SessionError(
                f"this try has used all {spec.max_episode_steps} control steps of the episode limit; "
                f"call check_success to confirm the outcome, then reset for a new try"
            )
        steps_allowed = min(max_steps, remaining)
        recording = self._recording
        request = StepRequest(
            target=tuple(float(v) for v in clipped),
            gripper=float(gripper),
            max_steps=steps_allowed,
            tolerance=tolerance,
            reach_radius=REACH_RADIUS if tolerance is None else tolerance,
            record=None
            if recording is None
            else (recording.camera, recording.writer.size[0], recording.writer.size[1], recording.every),
            steps_before=current.steps,
        )
        reply: StepReply = await self._call("step", request)
        steps_before = current.steps
        current.steps += reply.steps
        current.actions.append({"target": request.target, "gripper": request.gripper, "steps": reply.steps})
        if recording is not None:
            for frame in reply.frames:
                recording.writer.add(frame)
        if reply.success_at is not None and current.success_step is None:
            current.success_step = steps_before + reply.success_at
            self._write_episode(current)
        result: dict[str, Any] = {
            "steps": reply.steps,
            "reached": reply.reached,
            "distance": round(reply.distance, 4),
            "success": reply.success,
            "t": current.steps,
            "steps_left": spec.max_episode_steps - current.steps,
            "state": reply.state,
        }
        if not np.array_equal(clipped, requested):
            result["clipped_target"] = [round(float(v), 4) for v in clipped]
            result["note"] = "the target was outside the workspace and was clipped to its bounds"
        if steps_allowed < max_steps:
            result["note"] = f"only {steps_allowed} control steps were left in this try's episode limit"
        return result

    async def check_success(self) -> dict[str, Any]:
        current = self._current_try()
        success = await self._call("success")
        return {
            "success": success,
            "try": current.index,
            "t": current.steps,
            "succeeded_at_step": current.success_step,
        }

    async def record(self, action: str, camera: str | None, width: int, height: int) -> dict[str, Any]:
        if action == "stop":
            if self._recording is None:
                raise SessionError("no recording is running; call record with action='start' first")
            path, frames = self._stop_recording()
            return {"recording": False, "path": str(path), "frames": frames}
        current = self._current_try()
        if self._recording is not None:
            raise SessionError(
                f"a recording is already running ({self._recording.writer.path}); call record with action='stop' first"
            )
        camera = camera or self.cameras[0]
        self._check_camera(camera)
        if width % 2 or height % 2:
            raise SessionError("width and height must be even numbers (H.264 yuv420p)")
        every = max(1, round(self.action_spec.control_hz / RECORD_FPS_TARGET))
        path = self.out_dir / "videos" / f"try-{current.index}-t{current.steps}.mp4"
        writer = VideoWriter(path, width, height, fps=self.action_spec.control_hz / every)
        writer.add(await self._call("render", camera, width, height))
        self._recording = Recording(writer=writer, camera=camera, every=every)
        self._videos.append(str(path))  # listed from the start: even a killed server leaves it findable
        self.write_meta()
        return {
            "recording": True,
            "path": str(path),
            "camera": camera,
            "fps": round(self.action_spec.control_hz / every, 2),
        }

    def _stop_recording(self) -> tuple[Path | None, int]:
        recording, self._recording = self._recording, None
        if recording is None:
            return None, 0
        path = recording.writer.close()
        self.write_meta()
        return path, recording.writer.frames

    # --- results on disk -----------------------------------------------------------------------

    def _write_episode(self, current: Try) -> None:
        actions: list[dict[str, Any]] = []
        remaining = current.success_step or current.steps
        for action in current.actions:  # keep only what ran up to the first successful step
            if remaining <= 0:
                break
            actions.append({**action, "steps": min(action["steps"], remaining)})
            remaining -= action["steps"]
        episode = {
            "format": EPISODE_FORMAT,
            "benchmark": self.config.benchmark,
            "task": self.task_id,
            "seed": current.seed,
            "try": current.index,
            "steps": current.success_step,
            "control_hz": self.action_spec.control_hz,
            "actions": actions,
            "written_at": _now(),
        }
        write_json(self.out_dir / "episodes" / f"try-{current.index}.json", episode)
        write_json(self.out_dir / "episode.json", episode)
        if self._first_success is None:
            self._first_success = {"try": current.index, "seed": current.seed, "steps": current.success_step}
        self.write_meta()

    def write_meta(self) -> None:
        first = self._first_success
        write_json(
            self.out_dir / "meta.json",
            {
                "benchmark": self.config.benchmark,
                "task": self.task_id,
                "agent": self.config.agent,
                "success": first is not None,
                "num_tries": self._tries,
                "tries_to_success": first["try"] if first else None,
                "steps": first["steps"] if first else None,
                "seed": first["seed"] if first else (self._try.seed if self._try else self.config.seed),
                "episode": "episode.json" if first else None,
                "videos": [os.path.relpath(v, self.out_dir) for v in self._videos],
                "tool_calls": self.tool_calls,
                "simulator_crashes": self._crashes,
                "started_at": self._started_at,
                "updated_at": _now(),
            },
        )

    # --- shutdown ------------------------------------------------------------------------------

    async def _close_worker(self) -> None:
        worker, self._worker = self._worker, None
        if worker is not None:
            await worker.close()

    async def close(self) -> None:
        self._stop_recording()
        await self._close_worker()
        self.write_meta()
        self.call_log.close()
