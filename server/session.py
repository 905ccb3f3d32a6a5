"""One agent session: its simulator worker, its tries, and everything it writes to disk.

The MCP layer (`faea.server.tools`) is a thin shell over this class: it validates argument
types, turns `SessionError` into a `ToolError` the model can read, and logs the call.
Everything a session produces lands in its own folder, written as it happens:

* ``meta.json``: the running summary (success, tries, steps, tool calls), rewritten after every call;
* ``episode.json``: the actions of the latest successful try (``episodes/try-N.json`` keeps each);
* ``videos/try-N-tK.mp4``: recordings of try N from control step K (``-2``, ``-3``... when repeated);
* ``tool_calls.jsonl``: one line per tool call (`faea.server.calllog.CallLog`);
* ``worker.log``: what the simulator printed (LIBERO and robosuite are chatty).
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import anyio
import numpy as np

from faea.adapters.driver import REACH_RADIUS, Segment, SegmentResult
from faea.adapters.errors import FaeaError
from faea.server import protocol
from faea.server.calllog import CallLog
from faea.server.episode import episode_record
from faea.server.files import capped, now, write_json
from faea.server.pool import COLD, WorkerSource
from faea.server.worker import Worker, WorkerCrashed, WorkerError, WorkerHung, wait_for_exit

RECORD_FPS_TARGET = 30.0
MAX_RECORDED_FRAMES = 3000  # per recording: 100 s at 30 fps; frames stream to disk, this bounds the file


class SessionError(FaeaError):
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
    max_episode_steps: int | None = None  # None: the benchmark's own per-try limit
    session_dir: Path | None = None  # stdio: write the one session here instead of under out_root


@dataclass(frozen=True)
class SegmentRequest:
    """One segment as a tool call asks for it (validated by `SimSession.step`)."""

    target: list[float]
    gripper: float
    max_steps: int = 1
    tolerance: float | None = None
    orientation: list[float] | None = None
    angle_tolerance: float | None = None


@dataclass
class Try:
    index: int
    seed: int
    settle_steps: int = 0
    steps: int = 0
    actions: list[dict[str, Any]] = field(default_factory=list)
    success_step: int | None = None
    spoiled: str | None = None  # why the try cannot continue


class SimSession:
    """`workers` gives the session its simulator process: a fresh one (the default) or a warm one
    from a `faea.server.pool.WorkerPool`, handed back when the session ends."""

    def __init__(self, config: ServerConfig, session_id: str, out_dir: Path, workers: WorkerSource = COLD) -> None:
        self.config = config
        self.id = session_id
        self.out_dir = out_dir
        out_dir.mkdir(parents=True, exist_ok=True)
        self.task_id = config.task
        self.lock = anyio.Lock()  # one tool call at a time per session
        self.last_active = time.monotonic()
        self.calls = CallLog(out_dir / "tool_calls.jsonl", session_id)
        self._worker_log = out_dir / "worker.log"  # the worker writes it (its Start names it)
        self._worker_log.touch()
        self._workers = workers
        self._worker: Worker | None = None
        self._info: protocol.WorkerInfo | None = None
        self._try: Try | None = None
        self._tries = 0
        self._crashes = 0
        self._first_success: dict[str, Any] | None = None
        self._recording: protocol.RecordingStarted | None = None
        self._videos: list[str] = []
        self._started_at = now()
        self.write_meta()

    # --- worker lifecycle ----------------------------------------------------------------------

    @property
    def has_simulator(self) -> bool:
        return self._worker is not None and self._worker.alive

    async def start_worker(self) -> None:
        """Start the simulator if none is running (also used to warm a stdio session up)."""
        if self.has_simulator:
            return
        start = protocol.Start(
            self.config.benchmark, self.task_id, self.config.max_episode_steps, log_path=str(self._worker_log)
        )
        try:
            self._worker = await self._workers.acquire(start, self.config.start_timeout)
        except WorkerError as exc:
            self._worker = None
            raise SessionError(f"{exc}. Check the task id, or call reset to try starting it again.") from None
        self._info = self._worker.info

    @property
    def info(self) -> protocol.WorkerInfo:
        assert self._info is not None, "no simulator has started"
        return self._info

    async def _call(self, request: protocol.Request) -> Any:
        """Call the worker; a crash or hang loses the simulator (and the try), never the session."""
        worker = self._worker
        if worker is None:
            raise SessionError("no simulator is running: call reset to start one")
        try:
            return await worker.call(request, timeout=self.config.step_timeout)
        except (WorkerCrashed, WorkerHung) as exc:
            self._crashes += 1
            self._worker = None
            await self._workers.release(worker)  # already stopped: this only settles the account
            if self._try is not None:
                self._try.spoiled = str(exc)
            if self._recording is not None:  # ffmpeg finishes the file once its feeder is gone
                await wait_for_exit(self._recording.encoder_pid)
                self._recording = None
            self.write_meta()
            raise SessionError(f"{exc}; this try is lost. Call reset to start a fresh simulator.") from None
        except WorkerError as exc:
            if self._try is not None and isinstance(request, protocol.Step | protocol.Reset):
                self._try.spoiled = str(exc)
            raise SessionError(f"{exc}; call reset to start a new try.") from None

    # --- tools ---------------------------------------------------------------------------------

    async def reset(self, seed: int | None, task: str | None) -> dict[str, Any]:
        if task is not None and task != self.task_id:
            await self._switch_task(task)
        limit = self.config.max_tries
        if limit is not None and self._tries >= limit:
            raise SessionError(
                f"the try limit of this run ({limit} tries) is reached; no more resets. "
                "Stop here and report the outcome of your tries."
            )
        await self._stop_recording()
        await self.start_worker()
        seed = self.config.seed if seed is None else seed
        self._try = None
        reply: protocol.ResetReply = await self._call(protocol.Reset(seed))
        self._tries += 1
        self._try = Try(index=self._tries, seed=seed, settle_steps=reply.settle_steps)
        spec = self.info.action_spec
        opening = {
            "try": self._tries,
            "task": self.task_id,
            "instruction": self.info.task.instruction,
            "seed": seed,
            "action": spec.describe(),
            "cameras": list(self.info.cameras),
            "tries_left": None if limit is None else limit - self._tries,
            **reply.scene,
            "state": reply.state,
        }
        if reply.settle_steps:
            opening["settled_after_steps"] = reply.settle_steps
        return opening

    async def _switch_task(self, task: str) -> None:
        if not self.config.allow_task_switch:
            raise SessionError(
                f"this server is fixed to task {self.task_id!r}; it was not started with "
                f"--allow-task-switch. Call reset without `task`."
            )
        from faea.adapters.registry import check_task

        check_task(self.config.benchmark, task)  # a bad name is refused here and never sticks
        await self._stop_recording()
        await self._close_worker()
        self.task_id = task
        self._try = None

    def _current_try(self) -> Try:
        if self._try is None:
            raise SessionError("no try is running: call reset first (the server does not reset on its own)")
        if self._try.spoiled:
            raise SessionError(f"this try cannot continue ({self._try.spoiled}); call reset to start a new try")
        return self._try

    def _check_camera(self, camera: str) -> None:
        if camera not in self.info.cameras:
            raise SessionError(f"unknown camera {capped(camera)!r}; valid cameras: {', '.join(self.info.cameras)}")

    async def get_obs(
        self, camera: str | None, width: int, height: int
    ) -> tuple[dict[str, Any], protocol.PngImage | None]:
        current = self._current_try()
        if camera is not None:
            self._check_camera(camera)
        state = await self._call(protocol.Observe())
        observation = {"t": current.steps, **state}
        image = await self._call(protocol.Render(camera, width, height)) if camera is not None else None
        return observation, image

    def _segment(self, request: SegmentRequest, index: int, total: int) -> tuple[Segment, list[float] | None]:
        """A validated, clipped segment, and the clipped target when clipping changed it."""
        where = f"segment {index + 1} of {total}: " if total > 1 else ""
        spec = self.info.action_spec
        if len(request.target) != 3:
            raise SessionError(
                f"{where}target has {len(request.target)} numbers; give exactly 3, an absolute "
                f"end-effector position [x, y, z] in metres (orientation goes in `orientation`)"
            )
        if not all(math.isfinite(v) for v in request.target):
            raise SessionError(f"{where}target {request.target} is not finite; give three real numbers in metres")
        if not math.isfinite(request.gripper):
            raise SessionError(f"{where}gripper is not finite; give a number in [-1, 1] (-1 open, +1 closed)")
        if request.tolerance is not None and not math.isfinite(request.tolerance):
            raise SessionError(f"{where}tolerance is not finite; give a distance in metres or leave it out")
        orientation = None
        if request.orientation is not None:
            if not spec.orientation_control:
                raise SessionError(
                    f"{where}orientation is not controllable on {self.config.benchmark}: {spec.orientation}. "
                    "Call step again without `orientation`."
                )
            if len(request.orientation) != 3 or not all(math.isfinite(v) for v in request.orientation):
                raise SessionError(
                    f"{where}orientation must be 3 finite numbers [roll, pitch, yaw] in degrees, "
                    f"got {request.orientation}"
                )
            orientation = tuple(float(v) for v in request.orientation)
        requested = np.asarray(request.target, dtype=np.float64)
        clipped = spec.clip(requested)
        segment = Segment(
            target=(float(clipped[0]), float(clipped[1]), float(clipped[2])),
            gripper=float(request.gripper),
            max_steps=int(request.max_steps),
            tolerance=request.tolerance,
            orientation=orientation,  # type: ignore[arg-type]
            angle_tolerance=request.angle_tolerance,
        )
        changed = None if np.array_equal(clipped, requested) else [round(float(v), 4) for v in clipped]
        return segment, changed

    async def step(self, requests: list[SegmentRequest]) -> dict[str, Any]:
        current = self._current_try()
        built = [self._segment(r, i, len(requests)) for i, r in enumerate(requests)]
        limit = self.info.action_spec.max_episode_steps
        remaining = limit - current.steps
        if remaining <= 0:
            raise SessionError(
                f"this try has used all {limit} control steps of the episode limit; "
                f"call check_success to confirm the outcome, then reset for a new try"
            )
        reply: protocol.StepReply = await self._call(
            protocol.Step(tuple(s for s, _ in built), reach_radius=REACH_RADIUS, steps_left=remaining)
        )
        steps_before = current.steps
        for (segment, _), ran in zip(built, reply.segments, strict=False):
            current.actions.append(_action_record(segment, ran.steps))
            if ran.success_at is not None and current.success_step is None:
                current.success_step = current.steps + ran.success_at
            current.steps += ran.steps
        if current.success_step is not None and current.success_step > steps_before:
            self._write_episode(current)
        return self._step_result(current, built, reply, remaining)

    def _step_result(
        self,
        current: Try,
        built: list[tuple[Segment, list[float] | None]],
        reply: protocol.StepReply,
        remaining: int,
    ) -> dict[str, Any]:
        limit = self.info.action_spec.max_episode_steps
        ran_steps = sum(ran.steps for ran in reply.segments)
        result: dict[str, Any] = {**_segment_summary(reply.segments[-1]), "steps": ran_steps}
        notes: list[str] = []
        if len(built) > 1:
            result["segments"] = [
                {**_segment_summary(ran), **({"clipped_target": c} if c else {})}
                for ran, (_, c) in zip(reply.segments, built, strict=False)
            ]
            if len(reply.segments) < len(built):
                notes.append(_why_chain_stopped(reply.segments, len(built)))
        elif built[0][1] is not None:
            result["clipped_target"] = built[0][1]
        if any(c for _, c in built):
            notes.append("a target was outside the workspace and was clipped to its bounds")
        if sum(s.max_steps for s, _ in built) > remaining and ran_steps == remaining:
            notes.append(f"only {remaining} control steps were left in this try's episode limit")
        result.update(success=reply.success, t=current.steps, steps_left=limit - current.steps, state=reply.state)
        if reply.recorded_frames:
            result["recorded_frames"] = reply.recorded_frames
        if notes:
            result["notes"] = notes
        return result

    async def check_success(self) -> dict[str, Any]:
        current = self._current_try()
        success = await self._call(protocol.CheckSuccess())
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
            stopped = await self._stop_recording()
            assert stopped is not None
            result: dict[str, Any] = {"recording": False, "path": stopped.path, "frames": stopped.frames}
            if stopped.truncated:
                result["note"] = (
                    f"the recording reached its cap of {MAX_RECORDED_FRAMES} frames; later steps are not in it"
                )
            return result
        current = self._current_try()
        if self._recording is not None:
            raise SessionError(
                f"a recording is already running ({self._recording.path}); call record with action='stop' first"
            )
        camera = camera or self.info.cameras[0]
        self._check_camera(camera)
        if width % 2 or height % 2:
            raise SessionError("width and height must be even numbers (H.264 yuv420p)")
        spec = self.info.action_spec
        every = max(1, round(spec.control_hz / RECORD_FPS_TARGET))
        path = self._video_path(current)
        fps = spec.control_hz / every
        request = protocol.StartRecording(str(path), camera, width, height, every, fps, MAX_RECORDED_FRAMES)
        self._recording = await self._call(request)
        self._videos.append(str(path))  # listed from the start: even a killed server leaves it findable
        return {"recording": True, "path": str(path), "camera": camera, "fps": round(fps, 2)}

    def _video_path(self, current: Try) -> Path:
        folder = self.out_dir / "videos"
        path, n = folder / f"try-{current.index}-t{current.steps}.mp4", 1
        while path.exists() or str(path) in self._videos:
            n += 1
            path = folder / f"try-{current.index}-t{current.steps}-{n}.mp4"
        return path

    async def _stop_recording(self) -> protocol.RecordingStopped | None:
        if self._recording is None:
            return None
        self._recording = None
        if not self.has_simulator:
            return None
        return await self._call(protocol.StopRecording())

    # --- results on disk -----------------------------------------------------------------------

    def record_call(
        self, tool: str, arguments: dict[str, Any], result: str | None, duration_s: float, error: str | None
    ) -> None:
        """Log one tool call and bring meta.json's count up to date (after every call, errors too)."""
        self.calls.write(tool, arguments, result, duration_s, error)
        self.write_meta()

    def _write_episode(self, current: Try) -> None:
        episode = episode_record(
            benchmark=self.config.benchmark,
            task=self.task_id,
            seed=current.seed,
            try_index=current.index,
            success_step=current.success_step,
            spec=self.info.action_spec,
            settle_steps=current.settle_steps,
            actions=current.actions,
        )
        write_json(self.out_dir / "episodes" / f"try-{current.index}.json", episode)
        write_json(self.out_dir / "episode.json", episode)
        if self._first_success is None:
            self._first_success = {
                "try": current.index,
                "seed": current.seed,
                "steps": current.success_step,
                "episode_digest": episode["actions_digest"],
            }

    def write_meta(self) -> None:
        first = self._first_success
        limit = self._info.action_spec.max_episode_steps if self._info else self.config.max_episode_steps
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
                "max_episode_steps": limit,
                "episode": "episode.json" if first else None,
                "episode_digest": first["episode_digest"] if first else None,
                "videos": [str(Path(v).relative_to(self.out_dir)) for v in self._videos],
                "tool_calls": self.calls.count,
                "simulator_crashes": self._crashes,
                "started_at": self._started_at,
                "updated_at": now(),
            },
        )

    # --- shutdown ------------------------------------------------------------------------------

    async def _close_worker(self) -> None:
        worker, self._worker = self._worker, None
        if worker is not None:
            await self._workers.release(worker)

    async def close(self) -> None:
        with contextlib.suppress(SessionError):  # the simulator is gone; ffmpeg finished its recording
            await self._stop_recording()
        await self._close_worker()
        self.write_meta()
        self.calls.close()


def _action_record(segment: Segment, steps: int) -> dict[str, Any]:
    record: dict[str, Any] = {"target": list(segment.target), "gripper": segment.gripper}
    if segment.orientation is not None:
        record["orientation"] = list(segment.orientation)
    record["steps"] = steps
    return record


def _segment_summary(ran: SegmentResult) -> dict[str, Any]:
    summary: dict[str, Any] = {"steps": ran.steps, "reached": ran.reached, "distance": round(ran.distance, 4)}
    if ran.angle_error is not None:
        summary["angle_error"] = round(ran.angle_error, 1)
    if ran.stalled:
        summary["stalled"] = True
    return summary


def _why_chain_stopped(ran: list[SegmentResult], total: int) -> str:
    last = ran[-1]
    where = f"segment {len(ran)} of {total}"
    if last.success_at is not None:
        return f"success held at step {last.success_at} of {where}: the later segments were not run"
    if last.stalled:
        return f"{where} stalled (the hand stopped getting closer): the later segments were not run"
    return f"{where} did not reach its target: the later segments were not run"
