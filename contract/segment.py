"""One motion segment of a `step` call, as a caller asks for it: checked here, once, at the edge.

The MCP tool's input schema is built from these types (the first segment's fields are `step`'s own
arguments, the rest its `waypoints`), and every other caller (the Gymnasium env, the skills) builds
the same model: a wrong length, a value out of range or a non-finite number is refused when the
segment is made, with pydantic's message naming the field. What depends on the simulator (whether
its orientation is controllable; clipping to its workspace) is checked by the session.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

MAX_STEPS_PER_CALL = 500
Finite = Annotated[float, Field(allow_inf_nan=False)]

Target = Annotated[
    list[Finite],
    Field(
        min_length=3,
        max_length=3,
        description="absolute end-effector target [x, y, z] in metres, in the frame reset describes",
    ),
]
Gripper = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False, description="-1 fully open … +1 fully closed")]
MaxSteps = Annotated[
    int, Field(ge=1, le=MAX_STEPS_PER_CALL, description="control steps to run at most (1 = one raw step)")
]
Tolerance = Annotated[
    float | None,
    Field(
        gt=0.0, le=0.5, allow_inf_nan=False, description="stop early once the hand is within this many metres of target"
    ),
]
Orientation = Annotated[
    list[Finite] | None,
    Field(
        min_length=3,
        max_length=3,
        description="absolute hand orientation [roll, pitch, yaw] in degrees, world frame, extrinsic XYZ "
        "(as hand_rpy reports it); omit to hold the last commanded orientation. Only where reset says "
        "orientation is controllable",
    ),
]
AngleTolerance = Annotated[
    float | None,
    Field(
        gt=0.0,
        le=90.0,
        allow_inf_nan=False,
        description="degrees within which the orientation counts as reached (default 3)",
    ),
]


class Segment(BaseModel):
    """One further motion segment of a `step` call."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    target: Target
    gripper: Gripper
    max_steps: MaxSteps = 1
    tolerance: Tolerance = None
    orientation: Orientation = None
    angle_tolerance: AngleTolerance = None
