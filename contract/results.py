"""What each tool returns: one model per tool, and the parts they share.

Positions are metres, rotations ``*_rpy`` [roll, pitch, yaw] degrees (world frame, extrinsic XYZ), `t`
the control steps run in the current try. The privileged state is open-ended (its fields are the
task's: ``hand_pos``, ``<object>_pos``, ...), so it is a mapping, and the models that carry it allow its
fields beside their own. Every model drops what is not set (None) when dumped for the model.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from faea.contract.action import ActionSpace, Vec3
from faea.contract.goals import Predicate

State = dict[str, Any]
# The state's positions (m) and joint positions (m, rad) are rounded to this: 1 mm is below what the
# tasks need (the tightest, ManiSkill's peg insertion, has 3 mm of clearance; `distance` in step
# results keeps 0.1 mm), and it keeps a 7-object LIBERO scene near 150 tokens.
STATE_RESOLUTION = 0.001


class _Result(BaseModel):
    model_config = ConfigDict(extra="forbid")

    def dumped(self) -> dict[str, Any]:
        """The result as JSON data for the model: the fields that were given (a null included), no defaults."""
        return self.model_dump(mode="json", exclude_unset=True, by_alias=True)


class CancelledCall(BaseModel):
    """A call of this session that its client cancelled (its result was never seen): what it did."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    tool: str = Field(description="the tool that was cancelled")
    completed: bool = Field(
        description="false when the call did not run to its end: a step stopped early (`stopped_by`), "
        "or a simulator that had to be stopped (the try is lost)"
    )
    stopped_by: Literal["cancel", "timeout", "operator"] | None = Field(
        None,
        description="who stopped a step before its last control step: its client's cancel, the step timeout, or "
        "the operator (live view)",
    )
    steps_run: int | None = Field(None, description="control steps the cancelled step ran (they count)")
    t: int | None = Field(None, description="control steps of the try after it")
    try_: int | None = Field(None, alias="try", description="the try a cancelled reset started")


class Thresholds(BaseModel):
    """The benchmark's success condition as numbers (each set where the condition has it)."""

    model_config = ConfigDict(extra="forbid")

    distance_m: float | None = Field(None, description="the object's centre within this of goal_pos")
    horizontal_m: float | None = Field(
        None, description="the object within this of goal_pos (or its support) horizontally"
    )
    lift_m: float | None = Field(None, description="the object higher than this above the table top")
    above_m: float | None = Field(None, description="the object's centre this high above its support's")
    vertical_tolerance_m: float | None = Field(None, description="how far from `above_m` still counts")
    angle_rad: float | None = Field(None, description="the orientation within this of its goal")
    below_m: float | None = Field(None, description="the object's centre lower than this (still on the table)")
    at_rest: bool = Field(False, description="the robot (and the object) must be at rest when it holds")


class Goal(BaseModel):
    """The task's success condition: as predicates of faea's goal vocabulary (`predicates`, the same on
    every benchmark), in words (`success`), as numbers (`thresholds`); or why the vocabulary cannot state it."""

    model_config = ConfigDict(extra="forbid")

    predicates: list[Predicate] | None = Field(
        None, description="what must hold at the end, all of it (docs/skills.md's table turns each into skill calls)"
    )
    unstated: str | None = Field(None, description="why the goal vocabulary cannot state this task's goal")
    success: str | None = Field(None, description="the condition in words")
    thresholds: Thresholds | None = Field(None, description="the condition's numbers")
    meaning: list[str] | None = Field(None, description="what each predicate used means in the benchmark's own check")

    @model_validator(mode="after")
    def _stated_or_not(self) -> Goal:
        if self.predicates and self.unstated:
            raise ValueError("a goal is either stated (predicates) or unstated (why not), not both")
        return self


class ObjectGeometry(BaseModel):
    """One object's collision box (in its own frame) and, for a fixture, its fixed pose."""

    model_config = ConfigDict(extra="forbid")

    size: Vec3 = Field(description="half-extents in the object's frame (m)")
    center: Vec3 = Field((0.0, 0.0, 0.0), description="the box centre relative to the object's origin, its frame (m)")
    pos: Vec3 | None = Field(None, description="a fixture's position: it never moves, the state leaves it out")
    rpy: Vec3 | None = Field(None, description="a fixture's rotation (deg)")
    graspable: bool | None = Field(
        None, description="false where the gripper cannot lift it (fixed to a joint, or too flat or wide): push it"
    )


class JointGeometry(BaseModel):
    """An articulated joint: its kind, range, the ranges a goal tests, and where its handle is."""

    model_config = ConfigDict(extra="forbid")

    of: str = Field(description="the object or fixture the joint belongs to")
    type: Literal["slide", "hinge"]
    unit: Literal["m", "rad"] | None = Field(None, description="what its positions are in: metres (slide), radians")
    range: tuple[float, float] | None = Field(None, description="the joint's limits")
    open: tuple[float | None, float | None] | None = Field(None, description="its open range (null: unbounded)")
    closed: tuple[float | None, float | None] | None = Field(None, description="its closed range")
    on: tuple[float | None, float | None] | None = Field(None, description="its on range")
    off: tuple[float | None, float | None] | None = Field(None, description="its off range")
    axis: Vec3 | None = Field(None, description="slide: +qpos moves along it; hinge: +qpos turns about it")
    anchor: Vec3 | None = Field(None, description="a point of a hinge's axis (m)")
    top: float | None = Field(None, description="a knob's top height (m)")
    bar: Vec3 | None = Field(None, description="a knob's bar direction at reset")
    handle_pos: Vec3 | None = Field(None, description="its handle at reset (m)")
    open_direction: Vec3 | None = Field(None, description="where the handle goes as the joint opens")
    on_direction: Vec3 | None = Field(None, description="where the handle goes as the joint turns on")
    latch: str | None = Field(None, description="a joint that must be turned first, before this one moves (a lever)")


class RegionGeometry(BaseModel):
    """A goal region or point: where it is (the state's `<name>_pos`, or `pos` where it is fixed) and its size."""

    model_config = ConfigDict(extra="forbid")

    size: Vec3 | None = Field(None, description="half-extents in the world frame (m)")
    radius: float | None = Field(None, description="a goal point: within this (m) counts")
    pos: Vec3 | None = Field(None, description="where it is, when it never moves (else the state's <name>_pos)")
    reachable: bool | None = Field(None, description="false where it lies outside the hand's workspace: push to it")
    of: str | None = Field(None, description="the object or fixture it belongs to")
    joints: list[str] | None = Field(None, description="the joints Open/Close on this region test")


class Markers(BaseModel):
    """Markings to wipe off (robosuite Wipe): where each lies, and their radius."""

    model_config = ConfigDict(extra="forbid")

    pos: list[Vec3]
    radius: float


class Geometry(BaseModel):
    """The scene's sizes and fixed poses, given once per try (`get_obs` and `step` do not repeat them)."""

    model_config = ConfigDict(extra="forbid")

    objects: dict[str, ObjectGeometry] | list[str] = Field(
        default_factory=dict, description="per object its box and, for fixtures, its pose; in vision mode only names"
    )
    joints: dict[str, JointGeometry] | None = Field(None, description="articulated joints: ranges, handles")
    regions: dict[str, RegionGeometry] | None = Field(None, description="goal regions and points the task names")
    markers: Markers | None = Field(None, description="markings to wipe off")

    def names(self) -> set[str]:
        """Every name a goal may use: objects, regions, the owners of joints, and the markings."""
        found = set(self.objects)
        found |= set(self.regions or {})
        found |= {joint.of for joint in (self.joints or {}).values()}
        return found | ({"markers"} if self.markers is not None else set())


class ResetResult(_Result):
    try_: int = Field(alias="try", description="this try's number in the session")
    task: str = Field(description="the task id")
    instruction: str = Field(description="the task in words")
    seed: int = Field(description="the episode seed this try started from")
    action: ActionSpace = Field(description="what step's arguments mean here")
    cameras: list[str] = Field(description="the cameras get_obs and record take")
    tries_left: int | None = Field(None, description="resets left, where the server caps them")
    geometry: Geometry | None = Field(None, description="sizes, joints and regions of the scene")
    goal: Goal | None = Field(None, description="the benchmark's success condition")
    observation: str | None = Field(None, description="vision mode: what the state holds instead of poses")
    settled_after_steps: int | None = Field(None, description="no-op control steps the reset ran for objects to rest")
    state: State = Field(description="the initial state: hand_pos, <object>_pos, *_rpy, gripper, moving")
    cancelled_calls: list[CancelledCall] | None = Field(None, description="calls the client cancelled since")
    operator_notes: list[str] | None = Field(
        None, description="notes from the person watching (the live view): read them, they steer this run"
    )

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    @model_validator(mode="after")
    def _goal_names_the_scene(self) -> ResetResult:
        """A predicate names only what the geometry lists (a typo would send a client after nothing)."""
        if self.goal is None or not self.goal.predicates or self.geometry is None:
            return self
        known = self.geometry.names()
        unknown = sorted({n for p in self.goal.predicates for n in p.names()} - known)
        if unknown:
            raise ValueError(f"the goal names {', '.join(unknown)}, which the geometry does not list")
        return self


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
    reached: bool = Field(description="whether the (last) target was reached: within tolerance, or 1 cm")
    distance: float = Field(description="metres left to the (last) target")
    angle_error: float | None = Field(None, description="degrees from a commanded orientation")
    stalled: bool | None = Field(None, description="the hand stopped getting closer (blocked or out of reach)")
    safety: SafetyStop | None = Field(None, description="the safety supervisor's stop, if it stopped the motion")
    clipped_target: Vec3 | None = Field(None, description="the target as clipped to the workspace")
    segments: list[SegmentSummary] | None = Field(None, description="with waypoints: each segment that ran")
    success: bool = Field(description="the benchmark's success after the last step")
    t: int = Field(description="control steps of this try so far")
    steps_left: int = Field(description="control steps left in this try's episode limit")
    state: State = Field(description="the state after the last step")
    recorded_frames: int | None = Field(None, description="frames a running recording took during the call")
    stopped_by: Literal["timeout", "cancel", "operator"] | None = Field(
        None, description="who stopped the call early: the step timeout, its client, or the operator (live view)"
    )
    notes: list[str] | None = Field(None, description="what else to know: clipping, the episode limit, a chain's stop")
    cancelled_calls: list[CancelledCall] | None = Field(None, description="calls the client cancelled since")
    operator_notes: list[str] | None = Field(
        None, description="notes from the person watching (the live view): read them, they steer this run"
    )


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

    t: int = Field(description="control steps of this try so far")
    camera: CameraView | None = Field(None, description="with a depth camera: its pinhole model")
    pixels: list[dict[str, Any]] | None = Field(None, description="the asked pixels: depth (m) and world point")
    cancelled_calls: list[CancelledCall] | None = Field(None, description="calls the client cancelled since")
    operator_notes: list[str] | None = Field(
        None, description="notes from the person watching (the live view): read them, they steer this run"
    )


class SuccessResult(_Result):
    success: bool = Field(description="the benchmark's own check, now")
    try_: int = Field(alias="try")
    t: int = Field(description="control steps of this try so far")
    succeeded_at_step: int | None = Field(None, description="the first control step of this try where it held")
    cancelled_calls: list[CancelledCall] | None = Field(None, description="calls the client cancelled since")
    operator_notes: list[str] | None = Field(
        None, description="notes from the person watching (the live view): read them, they steer this run"
    )

    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class RecordResult(_Result):
    recording: bool = Field(description="whether a recording runs now")
    path: str | None = Field(None, description="the video file (H.264 mp4) under the session folder")
    uri: str | None = Field(None, description="the video as an MCP resource (record stop)")
    camera: str | None = Field(None, description="the camera it films")
    fps: float | None = Field(None, description="frames per second of the video")
    frames: int | None = Field(None, description="frames in the stopped video")
    note: str | None = Field(None, description="what else to know (the frame cap)")
    cancelled_calls: list[CancelledCall] | None = Field(None, description="calls the client cancelled since")
    operator_notes: list[str] | None = Field(
        None, description="notes from the person watching (the live view): read them, they steer this run"
    )
