"""The pipe protocol between the server and one simulator worker process.

The server (`faea.server.worker.handle.Worker`) and the child (`faea.server.child.serve.serve`) share one
Unix socket pair. Every message is one frame: an 8-byte big-endian length, then that many bytes
of a pickled pair ``(request id, dataclass from this module)`` (pickle is safe here: both ends are
this package, on this machine, over a socket pair no one else holds). A reply carries the id of
the request it answers, and the server hands a reply only to the call with that id. The exchange
is one request, one reply, in order:

1. the server sends `Start`; the child builds the simulator and answers `Ok(WorkerInfo)`, or
   `Failed("start", message)` and exits;
2. then any number of requests (`Reset`, `Observe`, `Step`, `Replay`, `CheckSuccess`, `Render`,
   `View`, `StartRecording`, `StopRecording`, `TraceStart`, `TraceNext`, `ReplayNative`), each answered
   `Ok(<the reply type named below>)` or `Failed(kind, message)`;
3. a warm worker (`faea.server.worker.pool`) is handed from session to session with another `Start`: the
   child then keeps its imports and either resets the simulator it holds (same task and settings, an
   adapter whose `clean_reset` is proven, nothing went wrong in it) or closes it and builds the new one;
4. `Close` (no reply): the child saves any recording, closes the simulator and exits.

While a request runs, the server may send `Cancel` with that request's id (no reply of its own):
a `Step` then stops after its current control step and answers as usual, its segments saying how
far they got (`SegmentResult.cancelled`); any other request just finishes. A `Cancel` for a request
already answered is ignored. A `Step` that runs for more than `FIRST_PROGRESS_S` also sends `Progress`
frames (its id, then every `PROGRESS_EVERY_S`) before its reply: how many control steps it has run.

`Watch` (no reply; sent at any time between frames) asks the child for a live view's frames: while
it is set, a running `Step` sends a `Frame` (a camera image, not its reply) now and then: after
`Watch.every_s` seconds of stepping, and so that rendering takes at most `WATCH_SHARE` of the stepping
time. `Watch(None)` stops them; nothing is rendered for the view otherwise, and rendering never
changes the simulation. (An idle session's frame is brought up to date with a `Render`.)

Failure kinds: ``simulator`` (the simulator refused or diverged: the try is spoiled, the process
lives), ``internal`` (a bug; the traceback goes to the child's stderr). A child that dies or
stops answering is detected by the server, not reported.

Videos are encoded in the child (the frames never cross the pipe) and images arrive as PNG bytes,
so a reply stays small however long a recorded segment is. A trace (the dataset export) is the
exception: its frames must reach the parent, so it comes in chunks of `TraceNext.max_steps`
control steps, raw arrays, each chunk one reply.
"""

from __future__ import annotations

import pickle
import struct
from dataclasses import dataclass
from typing import Any

from faea.adapters.driver import REACH_RADIUS, Segment
from faea.adapters.safety import SafetyLimits
from faea.server.replies import (  # noqa: F401  (re-exported: `protocol.X` names every message)
    Failed,
    NativeReplayReply,
    Observation,
    Ok,
    PngImage,
    RawImage,
    RecordingStarted,
    RecordingStopped,
    ReplayReply,
    Reply,
    ResetReply,
    SettleStep,
    StateReply,
    StepReply,
    TraceChunk,
    TracedStep,
    TraceHead,
    ViewReply,
    WorkerInfo,
)

HEADER = struct.Struct(">Q")
FIRST_PROGRESS_S = 1.0
PROGRESS_EVERY_S = 0.5
WATCH_SHARE = 1 / 20  # the most of a step's time a live view's rendering may take


# --- requests ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Start:
    benchmark: str
    task: str
    max_episode_steps: int | None = None
    observation: str = "state"  # "vision": proprioception and the goal only (`faea.server.observation`)
    latency: int = 0  # keep the states of this many past control steps (perturbed observations)
    safety: SafetyLimits | None = None  # checked at every control step of `Step` (`faea.adapters.safety`)
    # The file the simulator's own output goes to from now on (a session's worker.log); None: the
    # output the process was started with.
    log_path: str | None = None


@dataclass(frozen=True)
class Reset:
    seed: int
    # From now on the simulator's output goes to this file (a worker started before its session's
    # folder existed writes to a temporary one until its first reset); None: where it goes now.
    log_path: str | None = None


@dataclass(frozen=True)
class Observe:
    pass


@dataclass(frozen=True)
class Step:
    segments: tuple[Segment, ...]
    steps_left: int
    reach_radius: float = REACH_RADIUS  # `reached` without a tolerance: within this (the driver's rule)


@dataclass(frozen=True)
class Replay:
    """Run recorded segments exactly: each for its recorded number of steps, no early stop."""

    segments: tuple[Segment, ...]


@dataclass(frozen=True)
class CheckSuccess:
    pass


@dataclass(frozen=True)
class Render:
    camera: str
    width: int
    height: int
    raw: bool = False  # the pixels as an array (`RawImage`), not a PNG: for a caller that computes on them


@dataclass(frozen=True)
class View:
    """A camera's image with, as asked, its depth, its camera model and the 3-D points at some pixels."""

    camera: str
    width: int
    height: int
    depth: bool = False
    pixels: tuple[tuple[int, int], ...] = ()


@dataclass(frozen=True)
class StartRecording:
    path: str
    camera: str
    width: int
    height: int
    every: int  # film every n-th control step
    fps: float
    max_frames: int
    note: str = ""  # the video's comment metadata (`faea.server.session.recordings.Playback.note`)


@dataclass(frozen=True)
class StopRecording:
    pass


@dataclass(frozen=True)
class TraceStart:
    """Reset to `seed`, settle, and get ready to run `segments` exactly, as `Replay` does, recording
    every control step (`TraceNext`). `restart`: restore the settled state through
    `Restorable.set_sim_state` before the first step, so that a replay of the recorded native
    actions from the recorded first state reproduces the trace exactly. `sim_states`: record the
    simulator's full state before every step (and after the last)."""

    seed: int
    segments: tuple[Segment, ...]
    cameras: tuple[str, ...] = ()
    width: int = 128
    height: int = 128
    restart: bool = False
    sim_states: bool = False
    quality: str = "benchmark"  # the images' render quality (`Adapter.render`)


@dataclass(frozen=True)
class TraceNext:
    max_steps: int


@dataclass(frozen=True)
class ReplayNative:
    """From `state` (a `Restorable.sim_state` in a simulator reset to the same seed), run `actions`
    (native, one per control step); compare each step's resulting state with `expected` when given."""

    state: Any
    actions: Any  # (T, A) array
    expected: Any = None  # (T, S) array: the recorded states after steps 0..T-2 are expected[1:]


@dataclass(frozen=True)
class Progress:
    """Sent by the child during a long `Step` (not its reply): control steps run so far, of at most `total`."""

    steps: int
    total: int


@dataclass(frozen=True)
class Watch:
    """Live-view frames of `camera` (None: none) at `width` x `height`, at most one per `every_s` seconds."""

    camera: str | None
    width: int = 320
    height: int = 240
    every_s: float = 0.25


@dataclass(frozen=True)
class Frame:
    """Sent by the child while `Watch` is set (not a reply): the live view's image at control step `t`."""

    image: PngImage
    t: int


@dataclass(frozen=True)
class Cancel:
    """Stop the running request (the frame's id names it) at its next control step; no reply."""


@dataclass(frozen=True)
class Close:
    pass


Request = (
    Start
    | Reset
    | Observe
    | Step
    | Replay
    | CheckSuccess
    | Render
    | View
    | StartRecording
    | StopRecording
    | TraceStart
    | TraceNext
    | ReplayNative
    | Watch
    | Cancel
    | Close
)


def encode(request_id: int, message: Any) -> bytes:
    """One frame: the length, then the pickled ``(request_id, message)``."""
    payload = pickle.dumps((request_id, message), protocol=pickle.HIGHEST_PROTOCOL)
    return HEADER.pack(len(payload)) + payload


def decode(payload: bytes) -> tuple[int, Any]:
    """``(request id, message)`` of one frame's payload."""
    request_id, message = pickle.loads(payload)
    return request_id, message
