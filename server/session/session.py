"""One agent session: its simulator worker, its tries, and everything it writes to disk.

The MCP layer (`faea.server.mcp.tools`) is a thin shell over this class: it validates argument
types, turns `SessionError` into a `ToolError` the model can read, and logs the call. Every
state a tool returns passes `_seen` (the perturbation, `faea.server.session.perturb`); nothing else
does: success, the recorded episode and replay see the simulator as it is. What it writes, and
when: `faea.server.session.folder`."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Any

import anyio

from faea.contract import Observation, RecordResult, ResetResult, StepResult, SuccessResult
from faea.contract.segment import Segment
from faea.server import protocol
from faea.server.files import capped
from faea.server.session.calls import CallState
from faea.server.session.config import ServerConfig
from faea.server.session.errors import SessionError
from faea.server.session.folder import SessionFolder
from faea.server.session.ledger import Ledger
from faea.server.session.observing import CameraView, reset_result
from faea.server.session.perturb import Perturber
from faea.server.session.recordings import Recordings
from faea.server.session.simulator import Simulator, SimulatorLost, SimulatorRefused, SlotKeeper
from faea.server.session.stepping import SegmentError, build_segment, step_result
from faea.server.session.tries import Try
from faea.server.worker.handle import Worker
from faea.server.worker.pool import COLD, WorkerSource

__all__ = ["Segment", "ServerConfig", "SessionError", "SimSession"]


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
        self.task_id = config.task
        self.lock = anyio.Lock()  # one tool call at a time per session
        self.last_active = time.monotonic()
        self._try: Try | None = None
        self.tries = 0
        self.videos = Recordings(out_dir)
        spec = config.perturbation
        self._perturber = Perturber(spec, config.seed) if spec is not None and spec.active else None
        self.call = CallState()
        self.skill_memory: Any = None  # the skill tier's `Lessons`, across tries
        self.ledger = Ledger(self, SessionFolder(out_dir, session_id))  # the folder is made at the first reset
        self.folder, self.calls = self.ledger.folder, self.ledger.folder.calls
        self.ledger.write_meta()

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
        start = self.config.start_request(self.task_id, self.folder.worker_log_path())
        try:
            await self.simulator.start(start, self.config.start_timeout)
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
            await self.videos.lost()
            self.ledger.write_meta()
            raise SessionError(f"{exc}; this try is lost. Call reset to start a fresh simulator.") from None
        except SimulatorRefused as exc:
            if isinstance(request, protocol.Step | protocol.Reset):
                self._spoil(str(exc))
            raise SessionError(f"{exc}; call reset to start a new try.") from None

    def _spoil(self, why: str) -> None:
        if self._try is not None:
            self._try.spoiled = why
            self.ledger.save_try(self._try)

    # --- tools ---------------------------------------------------------------------------------

    async def reset(self, seed: int | None, task: str | None) -> ResetResult:
        if self.config.tries_left(self.tries) == 0:
            raise SessionError(
                f"the try limit of this run ({self.config.max_tries} tries) is reached; no more resets. "
                "Stop here and report the outcome of your tries."
            )
        previous = self.task_id
        if task is not None and task != self.task_id:
            await self._switch_task(task)
        self.ledger.end_try("reset")
        self.folder.create()
        await self.videos.stop_running(self._call, self.has_simulator)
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
        self.tries += 1
        self._try = Try(self.tries, seed, reply.settle_steps, state_digest_of=reply.state_digest_of)
        self._try.reached(reply.state_digest, reply.state, False)
        self.ledger.save_try(self._try)
        if self._perturber is not None:
            self._perturber.start_try(self.tries)
        state, tries_left = self._seen(reply.state, None), self.config.tries_left(self.tries)
        opening = reset_result(self.info, self.task_id, self.tries, seed, tries_left, reply, state, self.config)
        self.call.summary = {"try": self.tries}
        self._try.opening = ResetResult.model_validate(self.call.told(opening))
        return self._try.opening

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
        self.ledger.end_try("a task switch")
        await self.videos.stop_running(self._call, self.has_simulator)
        await self.simulator.stop()
        self.task_id = task
        self._try = None

    @property
    def current_or_none(self) -> Try | None:
        """The latest try (running, spoiled or ended), None before the first reset."""
        return self._try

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
    ) -> tuple[Observation, list[Any]]:
        """The state and, with `camera`, its images (depth and camera model too where asked); `raw`: arrays."""
        current = self.current_try()
        if camera is not None:
            self._check_camera(camera)
        elif depth or pixels:
            raise SessionError("depth and pixels need a camera: call get_obs with camera=<a name reset lists>")
        reply: protocol.StateReply = await self._call(protocol.Observe())
        observation = self.call.told({"t": current.steps, **self._seen(reply.state, reply.delayed)})
        if camera is None:
            return Observation.model_validate(observation), []
        view = CameraView(camera, width, height, depth, tuple((u, v) for u, v in pixels or []), raw)
        fields, images = await view.take(self._call, self.info, self.config)
        return Observation.model_validate(observation | fields), images

    async def step(self, requests: list[Segment], on_progress: Any = None) -> StepResult:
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
        self.ledger.safety.add(reply.segments, reply.safety_peaks, current.index, steps_before)
        self.ledger.save_try(current, succeeded)
        stopper = "timeout" if stopped_by == "timeout" else current.stopper
        timeout = self.config.step_timeout
        state = self._seen(reply.state, reply.delayed)
        result = step_result(built, reply, steps_before, remaining, limit, state, stopper, timeout)
        if "stopped_by" in result:
            self.call.summary["stopped_by"] = result["stopped_by"]
        self.call.summary |= {"steps_run": current.steps - steps_before, "t": current.steps}
        return StepResult.model_validate(self.call.told(result))

    async def check_success(self) -> SuccessResult:
        current = self.current_try()
        success = await self._call(protocol.CheckSuccess())
        result = {"success": success, "try": current.index, "t": current.steps}
        return SuccessResult.model_validate(self.call.told({**result, "succeeded_at_step": current.success_step}))

    async def record(self, action: str, camera: str | None, width: int, height: int) -> RecordResult:
        if action == "stop":
            return RecordResult.model_validate(self.call.told(await self.videos.stop(self._call)))
        current = self.current_try()
        camera = camera or self.info.cameras[0]
        self._check_camera(camera)
        hz = self.info.action_spec.control_hz
        started = await self.videos.start(self._call, current.index, current.steps, camera, width, height, hz)
        return RecordResult.model_validate(self.call.told(started))

    # --- results on disk (`faea.server.session.ledger`) -----------------------------------------

    def record_call(
        self, tool: str, arguments: dict[str, Any], result: str | None, duration_s: float, error: str | None
    ) -> None:
        """Log one tool call and bring meta.json's count up to date (after every call, errors too)."""
        if not self.closed:  # a call cut off by the session's end: its files are closed
            self.last_active = time.monotonic()  # idle from the end of a call: a long step is not idleness
            self.ledger.record_call(tool, arguments, result, duration_s, error)

    # --- shutdown ------------------------------------------------------------------------------

    async def close(self) -> None:
        """Save everything and stop the simulator; later calls are refused. Idempotent."""
        if self.closed:
            return
        with contextlib.suppress(SessionError):  # the simulator is gone; ffmpeg finished its recording
            await self.videos.stop_running(self._call, self.has_simulator)
        self.ledger.end_try("the session's end")
        await self.simulator.stop()
        self.ledger.write_meta()
        self.closed = True
        self.folder.close()
