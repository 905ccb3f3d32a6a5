"""What a person watching a session sees and steers (`faea.server.live.web` serves it, `faea.server.live.hub` keeps them).

Each session a call touches gets a `SessionLive`: its timeline of tool calls as they happen, the
latest camera frame, the task, its goal, its tries and their outcomes, `t` and the steps left, and
the operator's steering: notes (delivered once, in the agent's next tool result, as
``operator_notes``), pause (the next call waits) and "end this try" (a running step stops at its next
control step; further steps are refused until a reset).

Frames are rendered only while somebody watches (an open event stream): the session's worker is
then asked for them (`faea.server.protocol.Watch`); with nobody watching it is asked for none.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
import time
from typing import Any

import anyio
from mcp_types import CallToolResult

from faea.server import protocol
from faea.server.files import capped, capped_value
from faea.server.session.calls import NotesFull
from faea.server.session.session import SessionError, SimSession
from faea.server.worker.exits import WorkerError

MAX_TIMELINE = 5000  # calls a live session keeps for the page (its log on disk keeps them all)
SNAPSHOT_CALLS = 500  # the latest calls a snapshot carries (the page's first view of a session)
MAX_NOTE = 2000  # characters of one operator note
FRAME_SIZE = (320, 240)
SNAPSHOT_AFTER_S = 2.0  # an idle session's frame is brought up to date this long after its last call
_SHORT = 300  # characters of a result the timeline shows


class SteeringError(ValueError):
    """A steering request the session cannot take; the message says what is valid. `status` is the HTTP
    answer: 400 (not valid), 429 (valid, but the session cannot take more now)."""

    def __init__(self, message: str, status: int = 400) -> None:
        super().__init__(message)
        self.status = status


class PausedTooLong(SessionError):
    """A call waited out the idle timeout on a paused session (the session stays; the call may be made again)."""


class SessionLive:
    """One session as the page shows it, and the operator's steering of it."""

    def __init__(self, session: SimSession | None, title: dict[str, Any], public_id: str | None = None) -> None:
        self.session = session
        self.owner: str | None = session.owner if session is not None else None  # whose it is (`access.Principal`)
        self.id = public_id or secrets.token_hex(6)  # never derived from the session id (a secret)
        self.status: dict[str, Any] = {**title, "tries": [], "paused": False, "try_ended": False}
        self.timeline: list[dict[str, Any]] = []
        self.dropped = 0
        self.frame: protocol.Frame | None = None
        self.frame_seq = 0
        self.camera: str | None = None
        self.watchers = 0
        self._queues: set[asyncio.Queue[dict[str, Any]]] = set()
        self._resumed = anyio.Event()
        self._resumed.set()
        self._snapshot_due = 0.0

    # --- what the page reads -------------------------------------------------------------------

    @property
    def live(self) -> bool:
        return self.session is not None and not self.session.closed

    def summary(self) -> dict[str, Any]:
        keys = ("benchmark", "task", "seed", "instruction", "t", "steps_left", "success", "paused")
        return {"id": self.id, "live": self.live, "calls": len(self.timeline) + self.dropped} | {
            k: self.status.get(k) for k in keys
        }

    def snapshot(self) -> dict[str, Any]:
        """The page's first view of the session: its status and its latest `SNAPSHOT_CALLS` calls."""
        notes = self.session.call.pending_notes if self.session is not None else []
        status = {**self.status, "camera": self.camera, "notes_pending": notes, "live": self.live}
        timeline = self.timeline[-SNAPSHOT_CALLS:]
        earlier = len(self.timeline) + self.dropped - len(timeline)
        return {
            "id": self.id,
            "status": status,
            "timeline": timeline,
            "earlier_calls": earlier,
            "frame": self.frame_info(),
        }

    def frame_info(self) -> dict[str, Any] | None:
        if self.frame is None:
            return None
        return {"seq": self.frame_seq, "t": self.frame.t, "camera": self.camera}

    def subscribe(self) -> asyncio.Queue[dict[str, Any]]:
        """An event stream opened: somebody watches, so frames are rendered from now on."""
        queue: asyncio.Queue[dict[str, Any]] = asyncio.Queue(maxsize=256)
        self._queues.add(queue)
        self.watchers += 1
        self.sync_worker()
        self._snapshot_due = time.monotonic()
        return queue

    def unsubscribe(self, queue: asyncio.Queue[dict[str, Any]]) -> None:
        self._queues.discard(queue)
        self.watchers -= 1
        self.sync_worker()

    def close_streams(self) -> None:
        """End every open event stream (the view is shutting down)."""
        for queue in self._queues:
            with contextlib.suppress(asyncio.QueueFull):
                queue.put_nowait(None)  # type: ignore[arg-type]

    def publish(self, event: dict[str, Any]) -> None:
        for queue in self._queues:
            with contextlib.suppress(asyncio.QueueFull):  # a page that stopped reading misses events
                queue.put_nowait(event)

    # --- the calls, as they happen -------------------------------------------------------------

    async def before_call(self, tool: str, wait_limit: float | None = None) -> None:
        """Wait while the operator has paused the session: the session is not idle meanwhile; after
        `wait_limit` seconds (the idle timeout) the call is answered `PausedTooLong`, saying so."""
        if not self.status["paused"]:
            return
        self.publish({"type": "waiting", "tool": tool})
        began = time.monotonic()
        while self.status["paused"]:
            if self.session is not None:
                self.session.last_active = time.monotonic()  # a waiting call is no idleness
            left = None if wait_limit is None else began + wait_limit - time.monotonic()
            if left is not None and left <= 0:
                raise PausedTooLong(
                    f"the operator paused this session and has not resumed it for {wait_limit:g} s (the server's "
                    f"idle timeout); this {tool} call did not run. Call {tool} again to wait for the operator."
                )
            with anyio.move_on_after(min(1.0, left) if left is not None else 1.0):
                await self._resumed.wait()

    def call_started(self, tool: str, arguments: dict[str, Any]) -> dict[str, Any]:
        self.sync_worker()
        # As the call log keeps them: a client's huge arguments are cut, never kept whole in memory.
        arguments = capped_value(arguments)
        entry = {"index": len(self.timeline) + self.dropped + 1, "tool": tool, "arguments": arguments}
        entry |= {"started": time.time(), "running": True}
        self.timeline.append(entry)
        if len(self.timeline) > MAX_TIMELINE:
            self.timeline.pop(0)
            self.dropped += 1
        self.publish({"type": "call", "call": entry})
        return entry

    def call_ended(
        self, entry: dict[str, Any], result: Any, error: str | None, duration_s: float, refused: bool = False
    ) -> None:
        structured = result.structured_content if isinstance(result, CallToolResult) else None
        entry.update(running=False, duration_ms=round(duration_s * 1000, 1), error=error and capped(error, 2000))
        if refused:
            entry["refused"] = True
        if structured:
            entry["result"] = capped(_short(structured), _SHORT)
            entry["t"] = structured.get("t", structured.get("state", {}).get("t"))
            if structured.get("operator_notes"):
                entry["notes"] = structured["operator_notes"]
            self._absorb(entry["tool"], structured)
            hand = (structured.get("state") or {}).get("hand_pos")
            if hand is not None:
                entry["hand"] = hand
        entry["try"] = len(self.status["tries"]) or None
        if self.session is not None and self.session.call.interrupted:
            entry["cancelled"] = True
        self.publish({"type": "call", "call": entry})
        self.publish({"type": "status", "status": self.snapshot()["status"]})
        self._snapshot_due = time.monotonic() + SNAPSHOT_AFTER_S

    def refused(self, tool: str, arguments: dict[str, Any], message: str) -> None:
        self.call_ended(self.call_started(tool, arguments), None, message, 0.0, refused=True)

    def _absorb(self, tool: str, result: dict[str, Any]) -> None:
        """The status the page shows, from a result's typed fields."""
        status = self.status
        if tool == "reset":
            for key in ("task", "instruction", "goal", "cameras", "observation", "tries_left"):
                if key in result:
                    status[key] = result[key]
            status["cameras"] = [c for c in status.get("cameras") or [] if isinstance(c, str)]
            status["seed"] = result.get("seed", status.get("seed"))  # the try's own, not the server's default
            status["tries"].append({"try": result.get("try"), "seed": result.get("seed"), "success": False, "t": 0})
            status.update(t=0, success=False, try_ended=False, steps_left=result["action"].get("max_episode_steps"))
            if self.camera is None and result.get("cameras"):
                self.camera = result["cameras"][0]
                self.sync_worker()
        for key in ("t", "steps_left", "success", "safety_violations"):
            if key in result:
                status[key] = result[key]
        if "state" in result:
            status["state"] = result["state"]
        if status["tries"]:
            current = status["tries"][-1]
            current["t"] = status.get("t", current["t"])
            current["success"] = bool(current["success"] or result.get("success"))

    # --- frames --------------------------------------------------------------------------------

    def sync_worker(self) -> None:
        """Ask the session's simulator for frames exactly while somebody watches (and a camera is known)."""
        worker = self.session.worker if self.session is not None else None
        if worker is None:
            return
        wanted = self.camera is not None and self.watchers > 0
        worker.on_frame = self.on_frame
        worker.set_watch(protocol.Watch(self.camera, *FRAME_SIZE) if wanted else None)

    def on_frame(self, frame: protocol.Frame) -> None:
        self.frame, self.frame_seq = frame, self.frame_seq + 1
        self.publish({"type": "frame", "frame": self.frame_info()})

    async def refresh_frame(self) -> None:
        """An idle, watched session's frame, brought up to date after its last call (or a new camera)."""
        session = self.session
        if session is None or not self.watchers or self.camera is None or time.monotonic() < self._snapshot_due:
            return
        self._snapshot_due = float("inf")
        if session.lock.locked() or session.worker is None or session.closed or "t" not in self.status:
            return
        async with session.lock:
            worker = session.worker
            if worker is None or session.closed:
                return
            with contextlib.suppress(WorkerError):
                image = await worker.call(protocol.Render(self.camera, *FRAME_SIZE), timeout=30)
                self.on_frame(protocol.Frame(image, int(self.status.get("t") or 0)))

    # --- steering ------------------------------------------------------------------------------

    def note(self, text: Any) -> None:
        if not isinstance(text, str) or not text.strip() or len(text.strip()) > MAX_NOTE:
            raise SteeringError(f'a note is 1 to {MAX_NOTE} characters of text: {{"text": "..."}}')
        text = text.strip()
        if self.session is None or not self.live:
            raise SteeringError("this session has ended: a note can no longer reach its agent")
        try:
            self.session.call.add_note(text)
        except NotesFull as exc:
            raise SteeringError(str(exc), status=429) from None
        self.publish({"type": "note", "text": text, "pending": len(self.session.call.pending_notes)})

    def pause(self) -> None:
        """Hold the agent's next calls until `resume` (pausing a paused session changes nothing)."""
        if not self.status["paused"]:
            self.status["paused"] = True
            self._resumed = anyio.Event()
        self.publish({"type": "status", "status": self.snapshot()["status"]})

    def resume(self) -> None:
        """Release every call that waits."""
        self.status["paused"] = False
        self._resumed.set()
        self.publish({"type": "status", "status": self.snapshot()["status"]})

    def end_try(self) -> None:
        """End the running try: a running step or skill stops at its next control step (its client still reads
        what it ran), and every further call that moves the robot is refused until the agent resets."""
        if self.session is None or "t" not in self.status:
            raise SteeringError("no try is running: the agent has not called reset yet")
        try:
            current = self.session.current_try()
        except SessionError as exc:
            raise SteeringError(str(exc)) from None
        current.ended_by_operator = True
        self.status["try_ended"] = True
        worker = self.session.worker
        if worker is not None and self.session.lock.locked():
            worker.interrupt()
        self.publish({"type": "status", "status": self.snapshot()["status"]})

    def set_camera(self, camera: Any) -> None:
        cameras = self.status.get("cameras") or []
        if not isinstance(camera, str) or camera not in cameras:
            raise SteeringError(f"unknown camera {capped(str(camera), 100)!r}; valid cameras: {', '.join(cameras)}")
        self.camera = camera
        self.sync_worker()
        self._snapshot_due = time.monotonic()


def _short(result: dict[str, Any]) -> str:
    """A result in a line: its outcome fields, not the state."""
    import json

    keys = [k for k in result if k not in ("state", "action", "geometry", "goal", "instruction", "cameras")]
    return json.dumps({k: result[k] for k in keys}, separators=(",", ":"), default=str)
