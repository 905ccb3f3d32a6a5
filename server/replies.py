"""The replies of the pipe protocol (`faea.server.protocol`): what the child answers, each inside an
`Ok`, or `Failed`. `faea.server.protocol` imports them, so that ``protocol.X`` names every message."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from faea.adapters.base import ActionSpec, TaskInfo
from faea.adapters.driver import SegmentResult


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
class RawImage:
    pixels: Any  # uint8 (height, width, 3), as the adapter rendered it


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
