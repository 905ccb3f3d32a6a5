"""One agent session: its simulator worker, its tries, and everything it writes to disk.

The MCP layer (`faea.server.mcp.tools`) is a thin shell over this class: it validates argument
types, turns `SessionError` into a `ToolError` the model can read, and logs the call. Every
state a tool returns passes `_seen` (the perturbation, `faea.server.session.perturb`); nothing else
does: success, the recorded episode and replay see the simulator as it is.
Everything a session produces lands in its own folder, written as it happens:

* ``meta.json``: the running summary (success, tries, steps, tool calls; the observation mode,
  perturbation and safety limits it ran under, and the safety supervisor's violations), rewritten
  after every call;
* ``episode.json``: the actions of the latest successful try, up to its success;
* ``episodes/try-N.json``: every try, successful or not, as it goes (`faea.server.session.episode.try_record`);
* ``videos/try-N-tK.mp4``: recordings of try N from control step K (``-2``, ``-3``... when repeated);
* ``tool_calls.jsonl``: one line per tool call (`faea.server.session.calllog.CallLog`);
* ``worker.log``: what the simulator printed (LIBERO and robosuite are chatty).

The folder is made at the session's first `reset` (`faea.server.session.folder`): no try, no folder.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Any

import anyio

from faea.contract.errors import FaeaError
from faea.contract.segment import Segment
from faea.server import protocol
from faea.server.files import capped, now
from faea.server.observation import VISION_NOTE
from faea.server.session.calls import CallState
from faea.server.session.config import ServerConfig
from faea.server.session.folder import SessionFolder, TryContext
from faea.server.session.observing import CameraView
from faea.server.session.perturb import Perturber
from faea.server.session.recordings import MAX_RECORDED_FRAMES, Recordings
from faea.server.session.simulator import Simulator, SimulatorLost, SimulatorRefused, SlotKeeper
from faea.server.session.stepping import SafetyTally, SegmentError, build_segment, step_result
from faea.server.session.tries import Try
from faea.server.worker.handle import Worker
from faea.server.worker.pool import COLD, WorkerSource

__all__ = ["Segment", "ServerConfig", "SessionError", "SimSession"]


class SessionError(FaeaError):
    """A request the session cannot carry out; the message says what to do next."""


class SimSession:
    """`session_id` is secret (a digest of it is logged); `slots` caps running simulators (None: no
    cap); `workers` gives the session its simulator process: a fresh one (the default) or a warm one
    from a `faea.server.worker.pool.WorkerPool`, handed back when the session ends."""

    def __init__(
        self,
        config: ServerConfig,
        session_id: str,
        out_dir: Path,
        slots: SlotKeeper | None = None,
        workers: WorkerSource = COLD,
    ) -> None:
        self.config = config
        self.id = session_id
        self.owner: str | None = None  # the bearer client that opened it (HTTP with tokens; the live view's rule)
        self.simulator = Simulator(self, slots, workers)
        self.closed = False
        self.out_dir = out_dir
        self.folder = SessionFolder(out_dir, session_id)  # made at the first reset
        self.calls = self.folder.calls
        self.task_id = config.task
        self.lock = anyio.Lock()  # one tool call at a time per session
        self.last_active = time.monotonic()
        self._try: Try | None = None
        self._tries = 0
        self._videos = Recordings(out_dir)
        spec = config.perturbation
        self._perturber = Perturber(spec, config.seed) if spec is not None and spec.active else None
        self._safety = SafetyTally(config.safety)
        self._started_at = now()
        self.call = CallState()
        self.skill_memory: Any = None  # the skill tier's `Lessons`, across tries
        self.write_meta()

    # --- the simulator (`faea.server.session.simulator`) ----------------------------------------

    @property
    def has_simulator(self) -> bool:
        return self.simulator.alive

    @property
    def worker(self) -> Worker | None:
        return self.simulator.worker

    @property
    def info(self) -> protocol.WorkerInfo:
        assert self.simulator.info is not None, "no simulator has started"
        return self.simulator.info

    async def start_worker(self) -> None:
        """Start the simulator if none is running (also used to warm a stdio session up)."""
        if self.has_simulator:
            return
        if self.closed:
            raise SessionError("this session has ended; open a new session")
        config = self.config
        start = protocol.Start(
            config.benchmark,
            self.task_id,
            config.max_episode_steps,
            observation=config.observation,
            latency=self._perturber.spec.latency if self._perturber else 0,
            safety=config.safety if config.safety is not None and config.safety.active else None,
            log_path=self.folder.worker_log_path(),
        )
        try:
            await self.simulator.start(start, config.start_timeout)
        except SimulatorRefused as exc:
            raise SessionError(f"{exc}. Check the task id, or call reset to try starting it again.") from None

    def interrupt(self) -> None:
        """The client cancelled the call in progress: a running `step` stops after its current control
        step (`Worker.interrupt`); the call still runs to its end here, and what it did counts."""
        if not self.lock.locked():  # no call is running
            return
        self.call.interrupted = True
        self.simulator.interrupt()

    async def _call(self, request: protocol.Request, on_progress: Any = None) -> Any:
        """Call the simulator; a crash or hang loses it (and the try), never the session."""
        if self.simulator.worker is None:
            raise SessionError("no simulator is running: call reset to start one")
        try:
            return await self.simulator.call(request, self.config.step_timeout, on_progress)
        except SimulatorLost as exc:
            self._spoil(str(exc))
            await self._videos.lost()
            self.write_meta()
            raise SessionError(f"{exc}; this try is lost. Call reset to start a fresh simulator.") from None
        except SimulatorRefused as exc:
            if isinstance(request, protocol.Step | protocol.Reset):
                self._spoil(str(exc))
            raise SessionError(f"{exc}; call reset to start a new try.") from None

    def _spoil(self, why: str) -> None:
        if self._try is not None:
            self._try.spoiled = why
            self._save_try(self._try)

    # --- tools ---------------------------------------------------------------------------------

    async def reset(self, seed: int | None, task: str | None) -> dict[str, Any]:
        limit = self.config.max_tries
        if limit is not None and self._tries >= limit:
            raise SessionError(
                f"the try limit of this run ({limit} tries) is reached; no more resets. "
                "Stop here and report the outcome of your tries."
            )
        previous = self.task_id
        if task is not None and task != self.task_id:
            await self._switch_task(task)
        self._end_try("reset")
        self.folder.create()
        await self._stop_recording()
        try:
            await self.start_worker()
        except SessionError as exc:
            if self.task_id == previous:
                raise
            self.task_id = previous  # a task that cannot start does not stick either
            raise SessionError(f"{exc} The session stays on task {previous!r}.") from None
        seed = self.config.seed if seed is None else seed
        self._try = None
        worker = self.simulator.worker
        assert worker is not None
        log = str(self.folder.worker_log)
        moved = log if worker.log_path != log else None  # a worker started before the folder existed
        reply: protocol.ResetReply = await self._call(protocol.Reset(seed, log_path=moved))
        worker.log_path = log
        self._tries += 1
        self._try = Try(self._tries, seed, reply.settle_steps, state_digest_of=reply.state_digest_of)
        self._try.reached(reply.state_digest, reply.state, False)
        self._save_try(self._try)
        if self._perturber is not None:
            self._perturber.start_try(self._tries)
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
            "state": self._seen(reply.state, None),
        }
        if self.config.observation == "vision":
            opening["observation"] = VISION_NOTE
        if reply.settle_steps:
            opening["settled_after_steps"] = reply.settle_steps
        self.call.summary = {"try": self._tries}
        self._try.opening = opening
        return self.call.told(opening)

    def _seen(self, state: dict[str, Any], delayed: dict[str, Any] | None) -> dict[str, Any]:
        """A state as the tools return it: through the perturbation, when one is set."""
        return self._perturber.apply(state, delayed) if self._perturber is not None else state

    async def _switch_task(self, task: str) -> None:
        if not self.config.allow_task_switch:
            raise SessionError(
                f"this server is fixed to task {self.task_id!r}; it was not started with "
                f"--allow-task-switch. Call reset without `task`."
            )
        from faea.adapters.registry import check_task

        check_task(self.config.benchmark, task)  # a bad name is refused here and never sticks
        self._end_try("a task switch")
        await self._stop_recording()
        await self.simulator.stop()
        self.task_id = task
        self._try = None

    def current_try(self) -> Try:
        if self._try is None:
            raise SessionError("no try is running: call reset first (the server does not reset on its own)")
        if self._try.spoiled:
            raise SessionError(f"this try cannot continue ({self._try.spoiled}); call reset to start a new try")
        return self._try

    def _check_camera(self, camera: str) -> None:
        if camera not in self.info.cameras:
            raise SessionError(f"unknown camera {capped(camera)!r}; valid cameras: {', '.join(self.info.cameras)}")

    async def get_obs(
        self,
        camera: str | None,
        width: int,
        height: int,
        depth: bool | None = None,
        pixels: list[list[int]] | None = None,
        raw: bool = False,
    ) -> tuple[dict[str, Any], list[Any]]:
        """The state and, with `camera`, its images (depth and camera model too where asked); `raw`: arrays."""
        current = self.current_try()
        if camera is not None:
            self._check_camera(camera)
        elif depth or pixels:
            raise SessionError("depth and pixels need a camera: call get_obs with camera=<a name reset lists>")
        reply: protocol.StateReply = await self._call(protocol.Observe())
        observation = self.call.told({"t": current.steps, **self._seen(reply.state, reply.delayed)})
        if camera is None:
            return observation, []
        view = CameraView(camera, width, height, depth, tuple((u, v) for u, v in pixels or []), raw)
        fields, images = await view.take(self._call, self.info, self.config)
        return observation | fields, images

    async def step(self, requests: list[Segment], on_progress: Any = None) -> dict[str, Any]:
        """Run the segments; `on_progress(steps, total)` (async) hears how far a long step got."""
        current = self.current_try().movable()
        spec = self.info.action_spec
        try:
            built = [build_segment(r, i, len(requests), spec, self.config.benchmark) for i, r in enumerate(requests)]
        except SegmentError as exc:
            raise SessionError(str(exc)) from None
        limit = self.info.action_spec.max_episode_steps
        remaining = limit - current.steps
        if remaining <= 0:
            raise SessionError(
                f"this try has used all {limit} control steps of the episode limit; "
                f"call check_success to confirm the outcome, then reset for a new try"
            )
        reply: protocol.StepReply = await self._call(
            protocol.Step(tuple(s for s, _ in built), steps_left=remaining), on_progress
        )
        stopped_by = self.worker.stopped_by if self.worker is not None else None
        steps_before = current.steps
        succeeded = current.ran([s for s, _ in built], reply.segments)
        current.reached(reply.state_digest, reply.state, reply.success)
        self._safety.add(reply.segments, reply.safety_peaks, current.index, steps_before)
        self._save_try(current, succeeded)
        result, notes = step_result(built, reply.segments, steps_before, remaining)
        state = self._seen(reply.state, reply.delayed)
        result.update(success=reply.success, t=current.steps, steps_left=limit - current.steps, state=state)
        if reply.recorded_frames:
            result["recorded_frames"] = reply.recorded_frames
        if reply.segments and reply.segments[-1].cancelled:
            stopper = "timeout" if stopped_by == "timeout" else current.stopper
            result["stopped_by"] = self.call.summary["stopped_by"] = stopper
            if stopped_by == "timeout":
                notes.append(
                    f"the step timeout (--step-timeout {self.config.step_timeout:g} s) stopped this call after "
                    f"{current.steps - steps_before} control steps; they count in t and the episode"
                )
        if notes:
            result["notes"] = notes
        self.call.summary |= {"steps_run": current.steps - steps_before, "t": current.steps}
        return self.call.told(result)

    async def check_success(self) -> dict[str, Any]:
        current = self.current_try()
        success = await self._call(protocol.CheckSuccess())
        result = {"success": success, "try": current.index, "t": current.steps}
        return self.call.told({**result, "succeeded_at_step": current.success_step})

    async def record(self, action: str, camera: str | None, width: int, height: int) -> dict[str, Any]:
        if action == "stop":
            if self._videos.running is None:
                raise SessionError("no recording is running; call record with action='start' first")
            stopped = await self._stop_recording()
            assert stopped is not None
            result: dict[str, Any] = {"recording": False, "path": stopped.path, "frames": stopped.frames}
            if stopped.truncated:
                result["note"] = (
                    f"the recording reached its cap of {MAX_RECORDED_FRAMES} frames; later steps are not in it"
                )
            return self.call.told(result)
        current = self.current_try()
        if self._videos.running is not None:
            raise SessionError(
                f"a recording is already running ({self._videos.running.path}); call record with action='stop' first"
            )
        camera = camera or self.info.cameras[0]
        self._check_camera(camera)
        hz = self.info.action_spec.control_hz
        request = self._videos.start_request(current.index, current.steps, camera, width, height, hz)
        return self.call.told(self._videos.started(request, await self._call(request)))

    async def _stop_recording(self) -> protocol.RecordingStopped | None:
        if not self._videos.stopping() or not self.has_simulator:
            return None
        return await self._call(protocol.StopRecording())

    # --- results on disk -----------------------------------------------------------------------

    def record_call(
        self, tool: str, arguments: dict[str, Any], result: str | None, duration_s: float, error: str | None
    ) -> None:
        """Log one tool call and bring meta.json's count up to date (after every call, errors too)."""
        if self.closed:  # a call that was cut off by the session's end: its files are closed
            return
        self.last_active = time.monotonic()  # idle from the end of a call: a long step is not idleness
        notes = self.call.delivered if not self.call.interrupted else []
        self.calls.write(tool, arguments, result, duration_s, error, cancelled=self.call.interrupted, notes=notes)
        self.call.ended(tool, completed=error is None and "stopped_by" not in self.call.summary)
        self.write_meta()

    def _save_try(self, current: Try, succeeded: bool = False) -> None:
        """The try's episode as it stands, after each of its calls (`SessionFolder.save_try`)."""
        context = TryContext(self.config.benchmark, self.task_id, self.info.action_spec, self.config.conditions())
        self.folder.save_try(current, context, succeeded)

    def _end_try(self, ended_by: str) -> None:
        """The running try is over (a reset, a task switch, the session's end): its episode says so."""
        if self._try is not None and self._try.ended_by is None:
            self._try.ended_by = ended_by
            self._save_try(self._try)

    def write_meta(self) -> None:
        info = self.simulator.info
        limit = info.action_spec.max_episode_steps if info else self.config.max_episode_steps
        self.folder.write_meta(
            {
                "benchmark": self.config.benchmark,
                "task": self.task_id,
                "agent": self.config.agent,
                **self.folder.success_fields(self._try.seed if self._try else self.config.seed),
                "num_tries": self._tries,
                "tries": self.folder.tries,
                "max_episode_steps": limit,
                **self._videos.listed(),
                "tool_calls": self.calls.count,
                "simulator_crashes": self.simulator.crashes,
                "operator_notes": self.call.notes_delivered,
                **self.config.conditions(),
                "safety_violations": self._safety.total,
                "safety": self._safety.meta(),
                "started_at": self._started_at,
                "updated_at": now(),
            },
        )

    # --- shutdown ------------------------------------------------------------------------------

    async def close(self) -> None:
        """Save everything and stop the simulator; later calls are refused. Idempotent."""
        if self.closed:
            return
        with contextlib.suppress(SessionError):  # the simulator is gone; ffmpeg finished its recording
            await self._stop_recording()
        self._end_try("the session's end")
        await self.simulator.stop()
        self.write_meta()
        self.closed = True
        self.folder.close()
