"""The five primitive tools, as the model reads them: typed functions whose docstrings are their
descriptions and whose pydantic `Field` constraints are their input schemas (`faea.server.mcp.server`
registers them). Each finds its caller's session through the lifespan context (`run_call`) and returns
the contract's model (`faea.server.mcp.results.typed`); anticipated failures are raised as `ToolError`,
whose message (what was wrong, what is valid, what to call next) reaches the model.
"""

from __future__ import annotations

import contextlib
from collections.abc import Awaitable
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from mcp.server.mcpserver import Context
from mcp_types import CallToolResult
from pydantic import BaseModel, Field

from faea.contract import Observation, RecordResult, ResetResult, StepResult, SuccessResult
from faea.contract.segment import AngleTolerance, Gripper, MaxSteps, Orientation, Segment, Target, Tolerance
from faea.server.mcp.host_features import video_link
from faea.server.mcp.results import as_result
from faea.server.mcp.tool_calls import run_call
from faea.server.session.session import SimSession

MAX_WAYPOINTS = 20
MAX_PIXELS = 32


@dataclass(frozen=True)
class Registered:
    """A tool and how it is registered: read-only (a hint to hosts), and whether it returns a state (its
    description then says how states are observed, when that is not exactly)."""

    fn: Any
    read_only: bool = False
    states: bool = False


async def reset(
    ctx: Context,
    seed: Annotated[
        int | None,
        Field(
            ge=0,
            le=2**31 - 1,
            description="episode seed (a random seed or the benchmark's init-state index); "
            "omit to reuse the server's seed, so every try starts from the same scene",
        ),
    ] = None,
    task: Annotated[
        str | None,
        Field(max_length=200, description="switch to another task id; only if the server allows task switching"),
    ] = None,
) -> Annotated[CallToolResult, ResetResult]:
    """Start a new try of the task and return its instruction, the action space, the scene and the initial state.

    Call this first, and again whenever you want a fresh attempt (tries are counted). The result
    describes the action frame, the reachable workspace, control rate, gripper convention, whether
    the hand's orientation is controllable, and the per-try step limit. It also gives, once per try,
    the scene's geometry (object sizes as half-extents, joints with their ranges and handles, goal
    regions) and the task's structured goal where the benchmark has one; get_obs and step do not
    repeat these. Objects still moving after the reset settled are listed in the state as `moving`.
    """
    arguments = {"seed": seed, "task": task}
    return await run_call(ctx, "reset", arguments, lambda s: _result(s.reset(seed, task)))


async def get_obs(
    ctx: Context,
    camera: Annotated[
        str | None,
        Field(max_length=200, description="also return this camera's RGB image (names are listed by reset)"),
    ] = None,
    width: Annotated[int, Field(ge=16, le=1024, description="image width in pixels")] = 224,
    height: Annotated[int, Field(ge=16, le=1024, description="image height in pixels")] = 224,
    depth: Annotated[
        bool | None,
        Field(
            description="also return the camera's depth image (16-bit PNG, millimetres) and its intrinsics and "
            "extrinsics; default: on in vision-only mode, off otherwise"
        ),
    ] = None,
    pixels: Annotated[
        list[Annotated[list[int], Field(min_length=2, max_length=2)]] | None,
        Field(
            max_length=MAX_PIXELS,
            description="pixels [column, row] of the camera's image (row 0 at the top) whose depth and world "
            "position [x, y, z] in metres to return",
        ),
    ] = None,
) -> Annotated[CallToolResult, Observation]:
    """Return the state of the current try as compact JSON (metres, degrees).

    `t` is the number of control steps run in this try. Positions are `<name>_pos`, rotations
    `<name>_rpy` ([roll, pitch, yaw] degrees, world frame, extrinsic XYZ). With `camera`, the image
    of that camera is returned as well; with `depth`, also its depth image and the camera's pinhole
    model (`intrinsics` K, `extrinsics` world-to-camera, OpenCV axes: x right, y down, z forward), so a
    pixel [u, v] at depth d is the camera point d·K⁻¹[u, v, 1]; `pixels` returns that world point for
    the pixels you name. Requires a running try: call reset first.
    """

    async def body(session: SimSession) -> CallToolResult:
        observation, images = await session.get_obs(camera, width, height, depth, pixels)
        return as_result(observation, images)

    arguments = {"camera": camera, "width": width, "height": height, "depth": depth, "pixels": pixels}
    return await run_call(ctx, "get_obs", arguments, body)


async def step(
    ctx: Context,
    target: Target,
    gripper: Gripper,
    max_steps: MaxSteps = 1,
    tolerance: Tolerance = None,
    orientation: Orientation = None,
    angle_tolerance: AngleTolerance = None,
    waypoints: Annotated[
        list[Segment] | None,
        Field(
            max_length=MAX_WAYPOINTS,
            description="further segments to run in order after this one, each with the same fields "
            "(target, gripper, max_steps, tolerance, orientation, angle_tolerance)",
        ),
    ] = None,
) -> Annotated[CallToolResult, StepResult]:
    """Move the end effector toward an absolute target while holding a gripper command.

    Runs up to `max_steps` control steps toward `target` (stopping early once within `tolerance`
    metres, and within `angle_tolerance` degrees of `orientation` when one is given), so one call
    executes a whole motion segment; `max_steps=1` is a single raw control step. A segment also ends
    early, with `stalled: true`, when the hand stops getting closer (less than 1 mm over 10 steps):
    the target is blocked or out of reach. To let the gripper close or open in place, step to the
    current hand position with max_steps around 10-20 and no tolerance.
    `waypoints` chains further segments in the same call (a whole pick-and-place in one call): they
    run in order and stop at the first segment that stalls or does not reach its target, or as soon
    as the task succeeds; the result then has a per-segment summary and the final state once.
    Targets outside the workspace are clipped to its bounds and the result says so. Returns the steps
    run, whether the (last) target was reached (within `tolerance`, or 1 cm), the distance left, the
    angle error when an orientation was commanded, the new state and whether the task now succeeds.
    """
    first = Segment(
        target=target,
        gripper=gripper,
        max_steps=max_steps,
        tolerance=tolerance,
        orientation=orientation,
        angle_tolerance=angle_tolerance,
    )
    requests = [first, *(waypoints or [])]
    arguments = {
        **first.model_dump(mode="json"),
        "waypoints": [w.model_dump(mode="json", exclude_none=True) for w in waypoints] if waypoints else None,
    }

    async def progress(steps: int, total: int) -> None:
        # The call runs on even when its client is gone: a notification that cannot go out is dropped.
        with contextlib.suppress(Exception):
            await ctx.report_progress(steps, total, f"{steps} of at most {total} control steps")

    return await run_call(ctx, "step", arguments, lambda s: _result(s.step(requests, progress)))


async def check_success(ctx: Context) -> Annotated[CallToolResult, SuccessResult]:
    """Ask the benchmark itself whether the current try has succeeded.

    This is the benchmark's own success signal (not a heuristic). `succeeded_at_step` is the first
    control step of this try at which success held, if any; a successful try is saved as an episode.
    """
    return await run_call(ctx, "check_success", {}, lambda s: _result(s.check_success()))


async def record(
    ctx: Context,
    action: Annotated[Literal["start", "stop"], Field(description="start or stop a video of the current try")],
    camera: Annotated[
        str | None, Field(max_length=200, description="camera to film (default: the first one reset lists)")
    ] = None,
    width: Annotated[int, Field(ge=16, le=1024, multiple_of=2, description="video width in pixels")] = 480,
    height: Annotated[int, Field(ge=16, le=1024, multiple_of=2, description="video height in pixels")] = 480,
) -> Annotated[CallToolResult, RecordResult]:
    """Start or stop recording the current try as an H.264 mp4 (browser-playable).

    While recording, frames are captured as `step` runs. The video is saved under the session's
    output folder and its path returned; a reset, or the end of the session, also stops and saves it.
    """
    arguments = {"action": action, "camera": camera, "width": width, "height": height}

    async def body(session: SimSession) -> CallToolResult:
        result = await session.record(action, camera, width, height)
        if action == "stop" and result.path:
            link = video_link(result.path)
            return as_result(result.model_copy(update={"uri": link["uri"]}), links=[link])
        return as_result(result)

    return await run_call(ctx, "record", arguments, body)


async def _result(result: Awaitable[BaseModel]) -> CallToolResult:
    return as_result(await result)


PRIMITIVES = (
    Registered(reset, states=True),
    Registered(get_obs, read_only=True, states=True),
    Registered(step, states=True),
    Registered(check_success, read_only=True),
    Registered(record),
)
