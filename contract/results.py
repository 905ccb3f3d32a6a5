"""What each tool returns: one model per tool, and the parts they share.

Positions are metres, rotations ``*_rpy`` [roll, pitch, yaw] degrees (world frame, extrinsic XYZ), `t`
the control steps run in the current try. The privileged state is open-ended (its fields are the
task's: ``hand_pos``, ``<object>_pos``, ...), so it is a mapping, and the models that carry it allow its
fields beside their own. Every model drops what is not set (None) when dumped for the model.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from faea.contract.action import ActionSpace, Vec3

State = dict[str, Any]


class _Result(BaseModel):
    model_config = ConfigDict(extra="forbid")

    def dumped(self) -> dict[str, Any]:
        """The result as JSON data for the model: unset fields (None) left out, the state's fields kept."""
        return self.model_dump(mode="json", exclude_none=True, by_alias=True)


class CancelledCall(BaseModel):
    """A call of this session that its client cancelled (its result was never seen): what it did."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    tool: str
    completed: bool = Field(description="false when the simulator had to be stopped (the try is lost)")
    steps_run: int | None = Field(None, description="control steps the cancelled step ran (they count)")
    t: int | None = Field(None, description="control steps of the try after it")
    try_: int | None = Field(None, alias="try", description="the try a cancelled reset started")


class Thresholds(BaseModel):
    """The benchmark's success condition as numbers (each set where the condition has it)."""

    model_config = ConfigDict(extra="forbid")

    distance_m: float | None = Field(None, description="the object's centre within this of goal_pos")
    horizontal_m: float | None = Field(None, description="the object within this of goal_pos (or its support) horizontally")
    lift_m: float | None = Field(None, description="the object higher than this above the table top")
    above_m: float | None = Field(None, description="the object's centre this high above its support's")
    vertical_tolerance_m: float | None = Field(None, description="how far from `above_m` still counts")
    angle_rad: float | None = Field(None, description="the orientation within this of its goal")
    below_m: float | None = Field(None, description="the object's centre lower than this (still on the table)")
    at_rest: bool = Field(False, description="the robot (and the object) must be at rest when it holds")


class Goal(BaseModel):
    """The task's success condition: in words (`success`), as numbers (`thresholds`), and for LIBERO as
    BDDL predicates with their meaning."""

    model_config = ConfigDict(extra="forbid")

    success: str | None = None
    thresholds: Thresholds | None = None
    predicates: list[list[str]] | None = Field(None, description="LIBERO's goal: [predicate, argument...] each")
    meaning: list[str] | None = Field(None, description="what each predicate used means")


class Geometry(BaseModel):
    """The scene's sizes and fixed poses, given once per try (`get_obs` and `step` do not repeat them)."""

    model_config = ConfigDict(extra="forbid")

    objects: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="per object: size (half-extents, m), center (box centre from the origin)"
    )
    joints: dict[str, dict[str, Any]] | None = Field(None, description="articulated joints: ranges, handles")
    regions: dict[str, dict[str, Any]] | None = Field(None, description="goal regions the task names")
    markers: dict[str, Any] | None = Field(None, description="robosuite Wipe's markings")


class ResetResult(_Result):
    try_: int = Field(alias="try", description="this try's number in the session")
    task: str
    instruction: str
    seed: int
    action: ActionSpace
    cameras: list[str]
    tries_left: int | None = None
    geometry: Geometry | None = None
    goal: Goal | None = None
    observation: str | None = Field(None, description="vision mode: what the state holds instead of poses")
    settled_after_steps: int | None = Field(None, description="no-op control steps the reset ran for objects to rest")
    state: State
    cancelled_calls: list[CancelledCall] | None = None

    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class SafetyStop(BaseModel):
    """The safety supervisor's stop of a segment: the limit, the value that broke it, where, when."""

    model_config = ConfigDict(extra="forbid")

    limit: str
    value: float
    max: float
    unit: str
    body: str | None = None
    step: int


class SegmentSummary(BaseModel):
    model_config = ConfigDict(extra="forbid")

    steps: int
    reached: bool
    distance: float = Field(description="metres from the segment's target when it ended")
    angle_error: float | None = Field(None, description="degrees from its commanded orientation")
    stalled: bool | None = None
    safety: SafetyStop | None = None
    cancelled: bool | None = None
    clipped_target: Vec3 | None = None


class StepResult(_Result):
    steps: int = Field(description="control steps this call ran")
    reached: bool
    distance: float
    angle_error: float | None = None
    stalled: bool | None = None
    safety: SafetyStop | None = None
    clipped_target: Vec3 | None = None
    segments: list[SegmentSummary] | None = Field(None, description="with waypoints: each segment that ran")
    success: bool
    t: int
    steps_left: int
    state: State
    recorded_frames: int | None = None
    stopped_by: Literal["timeout", "cancel"] | None = None
    notes: list[str] | None = None
    cancelled_calls: list[CancelledCall] | None = None


class CameraView(BaseModel):
    """A depth camera's pinhole model at the image's size (OpenCV axes), as get_obs returns it."""

    model_config = ConfigDict(extra="allow")

    name: str
    width: int
    height: int
    intrinsics: list[list[float]]
    extrinsics: list[list[float]] = Field(description="world to camera, 4x4")
    position: Vec3
    convention: str
    depth_image: str | None = None


class Observation(_Result):
    """get_obs: `t` and the state's fields side by side, and with a depth camera its model and points."""

    model_config = ConfigDict(extra="allow")

    t: int
    camera: CameraView | None = None
    pixels: list[dict[str, Any]] | None = None
    cancelled_calls: list[CancelledCall] | None = None


class SuccessResult(_Result):
    success: bool = Field(description="the benchmark's own check, now")
    try_: int = Field(alias="try")
    t: int
    succeeded_at_step: int | None = Field(None, description="the first control step of this try where it held")
    cancelled_calls: list[CancelledCall] | None = None

    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class RecordResult(_Result):
    recording: bool
    path: str | None = None
    uri: str | None = Field(None, description="the video as an MCP resource (record stop)")
    camera: str | None = None
    fps: float | None = None
    frames: int | None = None
    note: str | None = None
    cancelled_calls: list[CancelledCall] | None = None
