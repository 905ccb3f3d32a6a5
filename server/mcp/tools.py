"""The MCP server: five tools over one simulator per session.

Each tool is a typed function; its docstring is what the model reads, and pydantic `Field`
constraints become the input schema. Anticipated failures are raised as `ToolError`, whose
message (what was wrong, what is valid, what to call next) reaches the model; the session keeps
working after any of them.
"""

from __future__ import annotations

import contextlib
import inspect
import json
from collections.abc import Awaitable, Callable, Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import Annotated, Any, Literal

from mcp.server.mcpserver import Context
from mcp.server.mcpserver.utilities.types import Image
from mcp_types import CallToolResult, ResourceLink, TextContent, ToolAnnotations
from pydantic import BaseModel, Field

from faea.contract import Observation, RecordResult, ResetResult, StepResult, SuccessResult
from faea.contract.segment import AngleTolerance, Gripper, MaxSteps, Orientation, Segment, Target, Tolerance
from faea.server.mcp.arguments import StrictServer
from faea.server.mcp.host_features import add_prompts, add_resources, video_link
from faea.server.mcp.lifespan import Lifespan
from faea.server.mcp.tool_calls import LateCancels, refused_call, run_call
from faea.server.session.registry import COLD, SessionRegistry, WorkerSource
from faea.server.session.session import ServerConfig, SimSession

MAX_WAYPOINTS = 20
MAX_PIXELS = 32
INSTRUCTIONS = """\
Robot manipulation simulator. Solve the task by trial and error on {source}:
reset → get_obs → step (absolute end-effector targets + gripper, optionally an orientation and
waypoints) → check_success; reflect and reset for another try. Every try starts from the same
initial state unless you pass a new seed.
"""
SKILLS_NOTE = """\
Skill tools (pick, place, push, insert, upright, reach, wipe, open, close, turn_on, turn_off, press) run
whole motions as step calls in the same try: name objects, regions and fixtures as reset's geometry and
goal name them; each returns outcome done, or failed with reason, detail and next. Resource
faea://skills/table says which calls bring each goal predicate about.
"""
# Appended to the descriptions of the tools that return a state, when the server perturbs them.
NOISY_NOTE = (
    "Object poses in the state come from a simulated perception stack: they may be noisy, biased, a few "
    "control steps old, or missing from a state. The hand and gripper readings are exact."
)
VISION_NOTE = (
    "Vision-only: the state holds the hand, the gripper and the task's goal, not the objects; find them in "
    "camera images (get_obs with camera returns RGB, depth and the camera's intrinsics and extrinsics)."
)


def _server_version() -> str:
    try:
        return version("faea")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "0+unknown"


def _compact(payload: Any) -> str:
    """Compact JSON for the model; whole-number floats are written as integers (90.0 as 90)."""
    return json.dumps(_integral(payload), separators=(",", ":"))


def _integral(value: Any) -> Any:
    if isinstance(value, float):
        return int(value) if value.is_integer() and abs(value) < 1e15 else value
    if isinstance(value, dict):
        return {k: _integral(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_integral(v) for v in value]
    return value


Register = Callable[..., Callable[[Callable[..., Any]], Callable[..., Any]]]


def _registrar(app: StrictServer, notes: list[str]) -> Register:
    """`register(read_only=, states=)` for `app`'s tools."""

    def register(read_only: bool = False, states: bool = False) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
        """Register a tool; its docstring, dedented, is what the model reads, and its return annotation
        (``Annotated[CallToolResult, <a faea.contract model>]``) its output schema.

        Tools that return a state (`states`) also say how it is observed, when that is not exactly.
        """

        def decorator(fn: Callable[..., Any]) -> Callable[..., Any]:
            annotations = ToolAnnotations(read_only_hint=read_only, destructive_hint=False, open_world_hint=False)
            description = inspect.cleandoc(fn.__doc__ or "")
            if states and notes:
                description += "\n\n" + " ".join(notes)
            return app.tool(description=description, annotations=annotations)(fn)

        return decorator

    return register


def typed(
    model: type[BaseModel], payload: dict[str, Any], images: Sequence[Any] = (), links: Sequence[dict] = ()
) -> CallToolResult:
    """A tool's result: `payload` checked against its contract `model`, as structured content (for hosts
    that read it) and as the same compact JSON in a text block (for hosts that read text), then any
    images and resource links. The model reads one or the other, never both."""
    # Exactly the fields the session gave (a null where it says "none yet"), none added as defaults.
    data = model.model_validate(payload).model_dump(mode="json", exclude_unset=True, by_alias=True)
    content: list[Any] = [TextContent(type="text", text=_compact(data))]
    content += [Image(data=image.data, format="png").to_image_content() for image in images]
    content += [ResourceLink(**link) for link in links]
    return CallToolResult(content=content, structured_content=data)


def build_server(
    config: ServerConfig,
    *,
    max_sessions: int = 1,
    idle_timeout: float | None = None,
    prewarm: bool = False,
    exit_on_signal: bool = False,
    registry: SessionRegistry | None = None,
    workers: WorkerSource = COLD,
    live: Any = None,
) -> StrictServer:
    """An MCP server for one benchmark task (see `Lifespan` for `prewarm`, `exit_on_signal`, `registry`,
    `workers`, `live`)."""
    lifespan = Lifespan(config, max_sessions, idle_timeout, prewarm, exit_on_signal, registry, workers, live)
    vision = config.observation == "vision"
    source = "camera images and the robot's own sensing" if vision else "privileged state"
    instructions = INSTRUCTIONS.format(source=source) + (SKILLS_NOTE if config.tools == "skills" else "")
    notes = [VISION_NOTE] if vision else []
    if config.perturbation is not None and config.perturbation.active:
        notes.append(NOISY_NOTE)
    app = StrictServer(
        "faea", version=_server_version(), instructions=instructions, lifespan=lifespan, log_level="WARNING"
    )
    register = _registrar(app, notes)
    for add_tool in (_add_reset, _add_get_obs, _add_step, _add_check_success, _add_record):
        add_tool(register)
    if config.tools == "skills":
        from faea.server.mcp.skill_tools import add_skill_table, add_skill_tools

        add_skill_tools(register, typed)
        add_skill_table(app)

    app.on_refusal = refused_call
    app._lowlevel_server.middleware.append(LateCancels())  # what a late-cancelled result carried goes out again
    app.seal_schemas()
    add_prompts(app, config)
    add_resources(app, config)
    return app


def _add_reset(register: Register) -> None:
    """Register `reset`."""

    @register(states=True)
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
        return await run_call(ctx, "reset", arguments, lambda s: _typed(ResetResult, s.reset(seed, task)))


def _add_get_obs(register: Register) -> None:
    """Register `get_obs`."""

    @register(read_only=True, states=True)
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
            return typed(Observation, observation, images)

        arguments = {"camera": camera, "width": width, "height": height, "depth": depth, "pixels": pixels}
        return await run_call(ctx, "get_obs", arguments, body)


def _add_step(register: Register) -> None:
    """Register `step`."""

    @register(states=True)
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

        return await run_call(ctx, "step", arguments, lambda s: _typed(StepResult, s.step(requests, progress)))


def _add_check_success(register: Register) -> None:
    """Register `check_success`."""

    @register(read_only=True)
    async def check_success(ctx: Context) -> Annotated[CallToolResult, SuccessResult]:
        """Ask the benchmark itself whether the current try has succeeded.

        This is the benchmark's own success signal (not a heuristic). `succeeded_at_step` is the first
        control step of this try at which success held, if any; a successful try is saved as an episode.
        """
        return await run_call(ctx, "check_success", {}, lambda s: _typed(SuccessResult, s.check_success()))


def _add_record(register: Register) -> None:
    """Register `record`."""

    @register()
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
            if action == "stop" and result.get("path"):
                link = video_link(result["path"])
                return typed(RecordResult, {**result, "uri": link["uri"]}, links=[link])
            return typed(RecordResult, result)

        return await run_call(ctx, "record", arguments, body)


async def _typed(model: type[BaseModel], result: Awaitable[dict[str, Any]]) -> CallToolResult:
    return typed(model, await result)
