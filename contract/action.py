"""The action space: what the shared action means on one simulator (shown to the model by `reset`).

Numbers are fields (metres, degrees, control steps); the sentences a model reads beside them
(`gripper_meaning`, `orientation_meaning`, `workspace`) are generated from those fields, and `notes`
keeps only what no field carries.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, computed_field

Vec3 = tuple[float, float, float]
CONVENTION = "[roll, pitch, yaw] degrees, world frame, extrinsic XYZ (as hand_rpy reports it)"
_AXES = {(1.0, 0.0, 0.0): "x", (0.0, 1.0, 0.0): "y", (0.0, 0.0, 1.0): "z"}


class ActionSpace(BaseModel):
    """The workspace is the box `position_low`..`position_high`, cut by the arm's reach: with `reach_radii`
    set, also inside the ellipsoid with those semi-axes around `reach_center`. It is the region the hand
    reaches at its held orientation (conformance drives to its corners and face centres and expects each
    within 1 cm). Targets outside it are clipped to it, and the step result says so."""

    # Its dump carries the generated sentences (computed fields) too; read back, they are ignored.
    model_config = ConfigDict(frozen=True, extra="ignore")

    frame: str = Field(description="the frame targets and positions are in: its axes")
    base_position: Vec3 | None = Field(None, description="the robot base's position in that frame (m)")
    base_facing: Vec3 | None = Field(None, description="the horizontal direction the robot base faces (unit vector)")
    position_low: Vec3 = Field(description="the workspace box's low corner (m)")
    position_high: Vec3 = Field(description="the workspace box's high corner (m)")
    reach_center: Vec3 | None = Field(None, description="the centre of the arm's reach ellipsoid (m)")
    reach_radii: Vec3 | None = Field(None, description="the reach ellipsoid's semi-axes x, y, z (m)")
    control_hz: float = Field(description="control steps per second")
    max_episode_steps: int = Field(description="control steps a try may run (the episode limit)")
    max_step_m: float | None = Field(None, description="the most the hand moves in one control step (m)")
    position_gain: float | None = Field(
        None,
        description="the position controller's gain (1/m): each control step commands the simulator's native "
        "action gain × (target − hand), less damping, clipped to ±1 per axis",
    )
    orientation_control: bool = Field(False, description="whether step(orientation=...) sets the hand's orientation")
    yaw_range_deg: tuple[float, float] | None = Field(
        None, description="the hand yaws this far below and above its yaw after reset (deg; the wrist's range)"
    )
    max_tilt_deg: float | None = Field(None, description="the most the hand tilts from pointing down (deg)")
    max_turn_deg_per_step: float | None = Field(None, description="the most the hand turns in one control step (deg)")
    closing_axis: Vec3 | None = Field(
        None, description="the hand-frame axis along which the fingers close (the frame hand_rpy describes)"
    )
    closing_steps: int | None = Field(None, description="control steps the fingers take from open to closed")
    gripper_closed_empty: float | None = Field(
        None, description="the state's gripper_opening with the fingers closed on nothing"
    )
    has_gripper: bool = Field(True, description="false where a tool is mounted instead (the gripper is ignored)")
    orientation_note: str = Field("", description="what the orientation's numbers do not say (why it is fixed)")
    notes: str = Field("", description="what no other field says")

    @computed_field(description="what step's target is")  # type: ignore[prop-decorator]
    @property
    def target(self) -> str:
        return "absolute end-effector position [x, y, z] in metres"

    @computed_field(description="the gripper command's meaning")  # type: ignore[prop-decorator]
    @property
    def gripper(self) -> str:
        if not self.has_gripper:
            return "a tool is mounted instead of a gripper: the gripper command is ignored"
        text = "gripper in [-1, 1]: -1 fully open, +1 fully closed"
        if self.closing_axis is not None:
            text += f"; the fingers close along the hand frame's {_axis_name(self.closing_axis)} axis"
        if self.closing_steps is not None:
            text += f", in about {self.closing_steps} control steps"
        return text

    @computed_field(description="the orientation's convention and limits")  # type: ignore[prop-decorator]
    @property
    def orientation(self) -> str:
        if not self.orientation_control:
            return f"not controllable: {self.orientation_note or 'the hand keeps its orientation'}"
        parts = [f"controllable: step(orientation=...) takes {CONVENTION}"]
        if self.yaw_range_deg is not None:
            low, high = self.yaw_range_deg
            parts.append(f"yaw from {low:+g}° to {high:+g}° of the reset yaw")
        if self.max_tilt_deg is not None:
            parts.append(f"tilts of up to about {self.max_tilt_deg:g}° from pointing down")
        if self.max_turn_deg_per_step is not None:
            parts.append(f"at most {self.max_turn_deg_per_step:g}° a control step")
        return "; ".join(parts)

    @computed_field(description="how the box and the reach make the workspace")  # type: ignore[prop-decorator]
    @property
    def workspace(self) -> str:
        text = "the box position_low..position_high"
        if self.reach_center is not None and self.reach_radii is not None:
            text += (
                ", inside the arm's reach: the ellipsoid with semi-axes reach_radii around reach_center; a target "
                "beyond the reach is pulled toward reach_center"
            )
        return text + "; targets outside it are clipped to it, and the step result says so"

    def describe(self) -> dict[str, Any]:
        """What the model reads (reset's ``action``): every field that is set, the sentences included."""
        return self.model_dump(mode="json", exclude_none=True, exclude_defaults=False)

    def clip(self, position: Any) -> np.ndarray:
        """A point of the workspace: `position` in the box, pulled toward the reach centre if beyond it."""
        point = np.clip(np.asarray(position, dtype=np.float64), self.position_low, self.position_high)
        if self.reach_center is None or self.reach_radii is None:
            return point
        center, radii = np.asarray(self.reach_center), np.asarray(self.reach_radii)
        for _ in range(4):  # pulling in may leave the box, clipping may leave the ellipsoid: alternate
            scale = float(np.linalg.norm((point - center) / radii))
            if scale <= 1.0 + 1e-9:
                break
            point = np.clip(center + (point - center) / scale, self.position_low, self.position_high)
        return point


def _axis_name(axis: Vec3) -> str:
    return _AXES.get(tuple(float(v) for v in axis), str(list(axis)))  # type: ignore[arg-type]
