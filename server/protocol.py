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
from dataclasses import dataclass, field
from typing import Any

from faea.adapters.base import ActionSpec, TaskInfo
from faea.adapters.driver import REACH_RADIUS, Segment, SegmentResult
from faea.adapters.safety import SafetyLimits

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


# --- replies -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorkerInfo:
    task: TaskInfo
    action_spec: ActionSpec
    cameras: tuple[str, ...]
    pid: int
    depth_cameras: bool = False  # the adapter renders depth and gives camera models (`adapters.sensing`)
    reused: bool = False  # this Start kept the simulator the worker held (reset, not rebuilt)
    builds: int = 1  # simulators this process has built so far (the pool retires busy builders)
    # The state's numeric fields and their sizes, as the tools return them (`Simulation.state_layout`).
    state_layout: tuple[tuple[str, int], ...] = ()
    scene_count: int | None = None  # seeds 0 .. scene_count - 1 only (`FixedScenes`); None: any seed


@dataclass(frozen=True)
class ResetReply:
    state: dict[str, Any]
    scene: dict[str, Any]
    settle_steps: int
    state_digest: str = ""  # of the simulator's whole state after the reset (`faea.server.child.state_digest`)
    state_digest_of: str = "sim_state"


@dataclass(frozen=True)
class StateReply:
    """The reply to `Observe`."""

    state: dict[str, Any]
    delayed: dict[str, Any] | None = None  # with `Start.latency`: the state that many control steps ago


@dataclass(frozen=True)
class StepReply:
    segments: list[SegmentResult]
    success: bool  # the benchmark's success after the last step
    state: dict[str, Any]
    recorded_frames: int = 0  # frames filmed during this call, when a recording runs
    delayed: dict[str, Any] | None = None  # with `Start.latency`: the state that many control steps ago
    safety_peaks: dict[str, float] = field(default_factory=dict)  # the largest values the supervisor saw
    state_digest: str = ""  # of the simulator's whole state after the call (`faea.server.child.state_digest`)


@dataclass(frozen=True)
class ViewReply:
    image: PngImage
    depth: PngImage | None  # 16-bit grayscale PNG, millimetres along the optical axis, 0 = nothing in range
    camera: dict[str, Any] | None  # `CameraModel.describe()`, where the adapter has depth cameras
    pixels: list[dict[str, Any]]  # per asked pixel: its depth (m) and world point (m)


@dataclass(frozen=True)
class ReplayReply:
    steps: int
    success_step: int | None  # first control step (1-based) at which success held
    final_success: bool
    state_digest: str = ""  # of the simulator's whole state after the last step
    state: dict[str, Any] = field(default_factory=dict)  # the state the tools would return then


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
class Observation:
    """What the dataset records of the scene at one instant (before a control step)."""

    state: dict[str, Any]  # the named privileged state (`Adapter.state`)
    hand_pos: tuple[float, float, float]  # metres, action frame, unrounded
    hand_quat: tuple[float, float, float, float]  # world frame, [w, x, y, z]
    gripper: float  # the state's gripper field (opening, or 1.0/0.0 for closed/open)
    images: dict[str, Any]  # camera -> (H, W, 3) uint8
    sim_state: Any = None  # `Restorable.sim_state`, when asked for
    proprio: dict[str, Any] = field(default_factory=dict)  # `Proprioceptive.proprioception`, where the adapter has it


@dataclass(frozen=True)
class TracedStep:
    """One control step: the observation before it, what was sent, and what came of it."""

    observation: Observation
    action: tuple[float, ...]  # abstract: target [x, y, z] m, orientation [roll, pitch, yaw] deg, gripper
    native: tuple[float, ...]  # `StepInfo.native`
    reward: float | None
    success: bool  # after the step
    joint_action: tuple[float, ...] | None = None  # the same step as joint targets, where the adapter says


@dataclass(frozen=True)
class SettleStep:
    native: tuple[float, ...]
    reward: float | None
    success: bool
    sim_state: Any = None  # after the step
    joint_action: tuple[float, ...] | None = None


@dataclass(frozen=True)
class TraceHead:
    instruction: str
    control_hz: float
    cameras: tuple[str, ...]
    settle: list[SettleStep]  # the no-op steps the reset ran, before the first traced step
    reset_sim_state: Any  # right after the reset, before settling (when sim_states)
    environment: dict[str, Any]  # `Restorable.env_description`, {} without the capability
    total_steps: int


@dataclass(frozen=True)
class TraceChunk:
    steps: list[TracedStep]
    final: Observation | None  # after the last step, with the last chunk
    state_digest: str = ""  # with the last chunk: of the simulator's whole state (`faea.server.child.state_digest`)


@dataclass(frozen=True)
class NativeReplayReply:
    steps: int
    success_step: int | None  # first control step (1-based) at which success held
    final_success: bool
    max_state_error: float | None  # largest |replayed - recorded| over every state number


@dataclass(frozen=True)
class Ok:
    value: Any = None


@dataclass(frozen=True)
class Failed:
    kind: str  # "start" | "simulator" | "internal"
    message: str
    details: dict[str, Any] = field(default_factory=dict)


Reply = Ok | Failed


def encode(request_id: int, message: Any) -> bytes:
    """One frame: the length, then the pickled ``(request_id, message)``."""
    payload = pickle.dumps((request_id, message), protocol=pickle.HIGHEST_PROTOCOL)
    return HEADER.pack(len(payload)) + payload


def decode(payload: bytes) -> tuple[int, Any]:
    """``(request id, message)`` of one frame's payload."""
    request_id, message = pickle.loads(payload)
    return request_id, message
