"""The MCP server: five tools over one simulator per session.

Each tool is a typed function; its docstring is what the model reads, and pydantic `Field`
constraints become the input schema. Anticipated failures are raised as `ToolError`, whose
message (what was wrong, what is valid, what to call next) reaches the model; the session keeps
working after any of them.
"""

from __future__ import annotations

import base64
import contextlib
import inspect
import json
import os
import signal
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from typing import Annotated, Any, Literal

import anyio
from mcp.server.mcpserver import Context, MCPServer
from mcp.server.mcpserver.exceptions import ToolError
from mcp_types import ImageContent, TextContent
from pydantic import Field

from faea.server.images import encode_png
from faea.server.registry import SessionRegistry, log_call, session_key
from faea.server.session import ServerConfig, SessionError, SimSession

MAX_STEPS_PER_CALL = 500
INSTRUCTIONS = """\
Robot manipulation simulator. Solve the task by trial and error on privileged state:
reset → get_obs → step (absolute end-effector targets + gripper) → check_success; reflect and
reset for another try. Every try starts from the same initial state unless you pass a new seed.
"""


def _compact(payload: Any) -> str:
    return json.dumps(payload, separators=(",", ":"))


def _summary(text: str, limit: int = 300) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def build_server(
    config: ServerConfig,
    *,
    max_sessions: int = 1,
    idle_timeout: float | None = None,
    prewarm: bool = False,
    exit_on_signal: bool = False,
) -> MCPServer[SessionRegistry]:
    """An MCP server for one benchmark task.

    `prewarm` starts the stdio session's simulator at once. `exit_on_signal` (stdio) makes SIGINT
    and SIGTERM save everything (videos, meta.json) and stop the simulators before the process
    exits: the stdio transport's blocked stdin reader would otherwise ignore SIGINT, and SIGTERM
    would kill the process mid-recording.
    """

    @asynccontextmanager
    async def lifespan(_: MCPServer[SessionRegistry]) -> AsyncIterator[SessionRegistry]:
        registry = SessionRegistry(config, max_sessions=max_sessions, idle_timeout=idle_timeout)
        async with anyio.create_task_group() as tasks:
            if prewarm:
                tasks.start_soon(_prewarm, registry)
            if exit_on_signal:
                tasks.start_soon(_exit_on_signal, registry)
            if idle_timeout is not None:
                tasks.start_soon(registry.reap_forever, min(idle_timeout / 4, 30.0))
            try:
                yield registry
            finally:
                tasks.cancel_scope.cancel()
                await registry.close_all()

    async def _prewarm(registry: SessionRegistry) -> None:
        session = await registry.get(session_key(None))
        # A failure here is reported to the model by its first reset, which tries again.
        async with session.lock:
            with contextlib.suppress(SessionError):
                await session.start_worker()

    async def _exit_on_signal(registry: SessionRegistry) -> None:
        with anyio.open_signal_receiver(signal.SIGINT, signal.SIGTERM) as signals:
            async for received in signals:
                await registry.close_all()
                os._exit(128 + received)

    app: MCPServer[SessionRegistry] = MCPServer(
        "faea", instructions=INSTRUCTIONS, lifespan=lifespan, log_level="WARNING"
    )

    def tool(fn: Callable[..., Any]) -> Callable[..., Any]:
        """Register a plain-text tool; its docstring, dedented, is what the model reads.

        Plain text, not structured output: Claude Code would otherwise forward the structured
        copy (`{"result": "..."}`) instead of our compact JSON.
        """
        return app.tool(description=inspect.cleandoc(fn.__doc__ or ""), structured_output=False)(fn)

    async def run(
        ctx: Context, tool: str, arguments: dict[str, Any], body: Callable[[SimSession], Awaitable[Any]]
    ) -> Any:
        """Find the caller's session, run `body` under its lock, log the call, map errors."""
        registry: SessionRegistry = ctx.request_context.lifespan_context
        try:
            session = await registry.get(session_key(ctx.request_context.request))
        except SessionError as exc:
            raise ToolError(str(exc)) from None
        async with session.lock:
            session.tool_calls += 1
            started = time.perf_counter()
            try:
                result = await body(session)
            except SessionError as exc:
                log_call(session, tool, arguments, None, time.perf_counter() - started, str(exc))
                session.write_meta()  # errors are rare: keep meta.json's call count current then too
                raise ToolError(str(exc)) from None
            except Exception as exc:
                log_call(session, tool, arguments, None, time.perf_counter() - started, f"internal: {exc!r}")
                raise
            text = result if isinstance(result, str) else result[0].text
            log_call(session, tool, arguments, _summary(text), time.perf_counter() - started, None)
            return result

    @tool
    async def reset(
        ctx: Context,
        seed: Annotated[
            int | None,
            Field(
                ge=0,
                description="episode seed (a random seed or the benchmark's init-state index); "
                "omit to reuse the server's seed, so every try starts from the same scene",
            ),
        ] = None,
        task: Annotated[
            str | None, Field(description="switch to another task id; only if the server allows task switching")
        ] = None,
    ) -> str:
        """Start a new try of the task and return its instruction, the action space and the initial state.

        Call this first, and again whenever you want a fresh attempt (tries are counted). The result
        describes the action frame, workspace bounds, control rate, gripper convention and the
        per-try step limit; read it before stepping.
        """
        arguments = {"seed": seed, "task": task}
        return await run(ctx, "reset", arguments, lambda s: _json(s.reset(seed, task)))

    @tool
    async def get_obs(
        ctx: Context,
        camera: Annotated[
            str | None, Field(description="also return this camera's RGB image (names are listed by reset)")
        ] = None,
        width: Annotated[int, Field(ge=16, le=1024, description="image width in pixels")] = 224,
        height: Annotated[int, Field(ge=16, le=1024, description="image height in pixels")] = 224,
    ) -> list[TextContent | ImageContent]:
        """Return the privileged state of the current try as compact JSON (positions in metres).

        `t` is the number of control steps run in this try. With `camera`, the image of that camera
        is returned as well. Requires a running try: call reset first.
        """

        async def body(session: SimSession) -> list[TextContent | ImageContent]:
            observation, image = await session.get_obs(camera, width, height)
            content: list[TextContent | ImageContent] = [TextContent(type="text", text=_compact(observation))]
            if image is not None:
                data = base64.b64encode(encode_png(image)).decode()
                content.append(ImageContent(type="image", data=data, mime_type="image/png"))
            return content

        return await run(ctx, "get_obs", {"camera": camera, "width": width, "height": height}, body)

    @tool
    async def step(
        ctx: Context,
        target: Annotated[
            list[float],
            Field(description="absolute end-effector target [x, y, z] in metres, in the frame reset describes"),
        ],
        gripper: Annotated[float, Field(ge=-1.0, le=1.0, description="-1 fully open … +1 fully closed")],
        max_steps: Annotated[
            int, Field(ge=1, le=MAX_STEPS_PER_CALL, description="control steps to run at most (1 = one raw step)")
        ] = 1,
        tolerance: Annotated[
            float | None,
            Field(gt=0.0, le=0.5, description="stop early once the hand is within this many metres of target"),
        ] = None,
    ) -> str:
        """Move the end effector toward an absolute target while holding a gripper command.

        Runs up to `max_steps` control steps toward `target` (stopping early once within `tolerance`
        metres, when given), so one call can execute a whole motion segment; `max_steps=1` is a single
        raw control step. To let the gripper close or open in place, step to the current hand position
        with max_steps around 10-20 and no tolerance. Targets outside the workspace are clipped to its
        bounds and the result says so. Returns the steps run, whether the target was reached (within
        `tolerance`, or 1 cm), the distance left, the new state and whether the task is now successful.
        """
        arguments = {"target": target, "gripper": gripper, "max_steps": max_steps, "tolerance": tolerance}
        return await run(ctx, "step", arguments, lambda s: _json(s.step(target, gripper, max_steps, tolerance)))

    @tool
    async def check_success(ctx: Context) -> str:
        """Ask the benchmark itself whether the current try has succeeded.

        This is the benchmark's own success signal (not a heuristic). `succeeded_at_step` is the first
        control step of this try at which success held, if any; a successful try is saved as an episode.
        """
        return await run(ctx, "check_success", {}, lambda s: _json(s.check_success()))

    @tool
    async def record(
        ctx: Context,
        action: Annotated[Literal["start", "stop"], Field(description="start or stop a video of the current try")],
        camera: Annotated[str | None, Field(description="camera to film (default: the first one reset lists)")] = None,
        width: Annotated[int, Field(ge=16, le=1024, multiple_of=2, description="video width in pixels")] = 224,
        height: Annotated[int, Field(ge=16, le=1024, multiple_of=2, description="video height in pixels")] = 224,
    ) -> str:
        """Start or stop recording the current try as an H.264 mp4 (browser-playable).

        While recording, frames are captured as `step` runs. The video is saved under the session's
        output folder and its path returned; a reset, or the end of the session, also stops and saves it.
        """
        arguments = {"action": action, "camera": camera, "width": width, "height": height}
        return await run(ctx, "record", arguments, lambda s: _json(s.record(action, camera, width, height)))

    return app


async def _json(result: Awaitable[dict[str, Any]]) -> str:
    return _compact(await result)
