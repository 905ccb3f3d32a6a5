"""The pipe protocol between the server and one simulator worker process.

The server (`faea.server.worker.Worker`) and the child (`faea.server.worker.serve`) share one
Unix socket pair. Every message is one frame: an 8-byte big-endian length, then that many bytes
of a pickled dataclass from this module (pickle is safe here: both ends are this package, on
this machine, over a socket pair no one else holds). The exchange is strictly one request, one
reply, in order:

1. the server sends `Start`; the child builds the simulator and answers `Ok(WorkerInfo)`, or
   `Failed("start", message)` and exits;
2. then any number of requests (`Reset`, `Observe`, `Step`, `Replay`, `CheckSuccess`, `Render`,
   `StartRecording`, `StopRecording`), each answered `Ok(<the reply type named below>)` or
   `Failed(kind, message)`;
3. a warm worker (`faea.server.pool`) is handed from session to session with another `Start`: the
   child then keeps its imports and either resets the simulator it holds (same task, an adapter
   whose `clean_reset` is proven, nothing went wrong in it) or closes it and builds the new one;
4. `Close` (no reply): the child saves any recording, closes the simulator and exits.

Failure kinds: ``simulator`` (the simulator refused or diverged: the try is spoiled, the process
lives), ``internal`` (a bug; the traceback goes to the child's stderr). A child that dies or
stops answering is detected by the server, not reported.

Videos are encoded in the child (the frames never cross the pipe) and images arrive as PNG bytes,
so a reply stays small however long a recorded segment is.
"""

from __future__ import annotations

import pickle
import struct
from dataclasses import dataclass, field
from typing import Any

from faea.adapters.base import ActionSpec, TaskInfo
from faea.adapters.driver import Segment, SegmentResult

HEADER = struct.Struct(">Q")


# --- requests ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Start:
    benchmark: str
    task: str
    max_episode_steps: int | None = None
    # The file the simulator's own output goes to from now on (a session's worker.log); None: the
    # output the process was started with.
    log_path: str | None = None


@dataclass(frozen=True)
class Reset:
    seed: int


@dataclass(frozen=True)
class Observe:
    pass


@dataclass(frozen=True)
class Step:
    segments: tuple[Segment, ...]
    reach_radius: float
    steps_left: int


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


@dataclass(frozen=True)
class StartRecording:
    path: str
    camera: str
    width: int
    height: int
    every: int  # film every n-th control step
    fps: float
    max_frames: int


@dataclass(frozen=True)
class StopRecording:
    pass


@dataclass(frozen=True)
class Close:
    pass


Request = Start | Reset | Observe | Step | Replay | CheckSuccess | Render | StartRecording | StopRecording | Close


# --- replies -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorkerInfo:
    task: TaskInfo
    action_spec: ActionSpec
    cameras: tuple[str, ...]
    pid: int
    reused: bool = False  # this Start kept the simulator the worker held (reset, not rebuilt)
    builds: int = 1  # simulators this process has built so far (the pool retires busy builders)


@dataclass(frozen=True)
class ResetReply:
    state: dict[str, Any]
    scene: dict[str, Any]
    settle_steps: int


@dataclass(frozen=True)
class StepReply:
    segments: list[SegmentResult]
    success: bool  # the benchmark's success after the last step
    state: dict[str, Any]
    recorded_frames: int = 0  # frames filmed during this call, when a recording runs


@dataclass(frozen=True)
class ReplayReply:
    steps: int
    success_step: int | None  # first control step (1-based) at which success held
    final_success: bool


@dataclass(frozen=True)
class PngImage:
    data: bytes
    width: int
    height: int


@dataclass(frozen=True)
class RecordingStarted:
    path: str
    encoder_pid: int  # ffmpeg's process: the server waits for it if the worker dies mid-recording


@dataclass(frozen=True)
class RecordingStopped:
    path: str | None
    frames: int
    truncated: bool = False  # the frame cap was reached: later steps were not filmed


@dataclass(frozen=True)
class Ok:
    value: Any = None


@dataclass(frozen=True)
class Failed:
    kind: str  # "start" | "simulator" | "internal"
    message: str
    details: dict[str, Any] = field(default_factory=dict)


Reply = Ok | Failed


def encode(message: Any) -> bytes:
    payload = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return HEADER.pack(len(payload)) + payload


def decode(payload: bytes) -> Any:
    return pickle.loads(payload)
