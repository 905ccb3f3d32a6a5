"""How one tool call runs: its session found, its lock held, run to its end even when its client
cancels it, logged, and its anticipated failures raised as `ToolError` (the message the model reads)."""

from __future__ import annotations

import time
from collections.abc import Awaitable, Callable
from typing import Any

import anyio
from mcp.server.mcpserver import Context
from mcp.server.mcpserver.exceptions import ToolError
from mcp_types import CallToolResult, ImageContent, TextContent

from faea.contract.errors import FaeaError
from faea.server.live.session_live import SessionLive
from faea.server.mcp.identity import client_of
from faea.server.session.registry import LOCAL_SESSION, SESSION_HEADER, SessionRegistry, mcp_key
from faea.server.session.session import SessionError, SimSession


async def run_call(
    ctx: Context, name: str, arguments: dict[str, Any], body: Callable[[SimSession], Awaitable[Any]]
) -> Any:
    """Find the caller's session and run `body` under its lock, to its end (`_whole_call`)."""
    registry: SessionRegistry = ctx.request_context.lifespan_context
    try:
        session = await session_for(ctx, registry)
    except SessionError as exc:
        raise ToolError(str(exc)) from None
    live = registry.live.of(session) if registry.live is not None else None
    if live is not None:
        try:  # the operator may have paused the session: the call waits, at most the idle timeout
            await live.before_call(name, registry.idle_timeout)
        except SessionError as exc:
            raise ToolError(str(exc)) from None
    request_id = str(ctx.request_context.request_id)
    async with session.lock:
        if session.closed:  # it ended while this call waited for the one before
            raise ToolError("this session has ended; open a new session")
        if live is None:
            return await _whole_call(session, name, arguments, body, request_id)
        return await _watched_call(live, session, name, arguments, body, request_id)


async def _watched_call(
    live: SessionLive,
    session: SimSession,
    name: str,
    arguments: dict[str, Any],
    body: Callable[[SimSession], Awaitable[Any]],
    request_id: str,
) -> Any:
    """`_whole_call`, shown on the live view as it starts and ends."""
    entry = live.call_started(name, arguments)
    started = time.perf_counter()
    try:
        result = await _whole_call(session, name, arguments, body, request_id)
    except anyio.get_cancelled_exc_class():
        live.call_ended(entry, None, "cancelled by its client (it ran to its end)", time.perf_counter() - started)
        raise
    except Exception as exc:
        message = str(exc) if isinstance(exc, ToolError) else f"internal: {exc!r}"
        live.call_ended(entry, None, message, time.perf_counter() - started)
        raise
    live.call_ended(entry, result, None, time.perf_counter() - started)
    return result


async def _whole_call(
    session: SimSession,
    name: str,
    arguments: dict[str, Any],
    body: Callable[[SimSession], Awaitable[Any]],
    request_id: str | None = None,
) -> Any:
    """Run one call to its end even when its client cancels it (an MCP ``notifications/cancelled``,
    a client that leaves, the server shutting down): the session is told (a running `step` stops at its
    next control step), and the call finishes, is logged and counted, before the cancellation goes on.
    So the simulator and the session never disagree about what ran, and the next call gets its own reply.
    """
    outcome: dict[str, Any] = {}
    finished = anyio.Event()

    async def whole() -> None:
        with anyio.CancelScope(shield=True):
            try:
                outcome["result"] = await _logged_call(session, name, arguments, body)
            except BaseException as exc:  # handed to the caller below
                outcome["error"] = exc
            finally:
                finished.set()

    session.call.begin(request_id)
    async with anyio.create_task_group() as tasks:
        tasks.start_soon(whole)
        try:
            await finished.wait()
        except anyio.get_cancelled_exc_class():
            session.interrupt()
            raise
    if "error" in outcome:
        raise outcome["error"]
    return outcome["result"]


async def _logged_call(
    session: SimSession, name: str, arguments: dict[str, Any], body: Callable[[SimSession], Awaitable[Any]]
) -> Any:
    """`body`, logged, its anticipated failures raised as `ToolError`."""
    started = time.perf_counter()
    try:
        result = await body(session)
    except FaeaError as exc:  # anticipated: the message tells the model its next move
        session.record_call(name, arguments, None, time.perf_counter() - started, str(exc))
        raise ToolError(str(exc)) from None
    except Exception as exc:
        session.record_call(name, arguments, None, time.perf_counter() - started, f"internal: {exc!r}")
        raise
    session.record_call(name, arguments, _logged(result), time.perf_counter() - started, None)
    return result


async def refused_call(name: str, arguments: dict[str, Any], message: str, ctx: Context) -> None:
    """A call the schema refused still counts, and is logged, like any other."""
    registry: SessionRegistry = ctx.request_context.lifespan_context
    try:
        session = await session_for(ctx, registry)
    except SessionError:
        return
    session.record_call(name, arguments, None, 0.0, message)
    if registry.live is not None:
        registry.live.of(session).refused(name, arguments, message)


def _logged(result: Any) -> str:
    """A tool result as the call log keeps it: the whole text, an image by its size only."""
    if isinstance(result, str):
        return result
    blocks = result.content if isinstance(result, CallToolResult) else result
    parts = []
    for block in blocks:
        if isinstance(block, TextContent):
            parts.append(block.text)
        elif isinstance(block, ImageContent):
            parts.append(f"<{block.mime_type} image, {len(block.data) * 3 // 4} bytes>")
    return "\n".join(parts)


class LateCancels:
    """Server middleware: a ``notifications/cancelled`` for a call that had already ended (the cancel came
    after the result was sent) means its client never read that result; what it carried (notes, notices)
    goes out again with the session's next result (`faea.server.session.calls.CallState.unread`)."""

    async def __call__(self, ctx: Any, call_next: Any) -> Any:
        answer = await call_next(ctx)
        if ctx.request_id is None and ctx.method == "notifications/cancelled":
            request_id = (ctx.params or {}).get("requestId")
            registry: SessionRegistry = ctx.lifespan_context
            key = _key_of(ctx, registry)
            session = registry.find(key) if key is not None and request_id is not None else None
            if session is not None:
                session.call.unread(str(request_id))
        return answer


def _key_of(context: Any, registry: SessionRegistry) -> str | None:
    """The registry key of the session a request context belongs to (None: none it may name)."""
    request = context.request
    if request is None:
        return LOCAL_SESSION
    connection = getattr(context.session, "_connection", None)
    session_id = getattr(connection, "session_id", None)
    if connection is not None and session_id:
        return mcp_key(session_id)
    try:
        return registry.resolve_token(request.headers.get(SESSION_HEADER), client_of(request.scope.get("user")))
    except SessionError:
        return None


async def session_for(ctx: Any, registry: SessionRegistry) -> SimSession:
    """The session of the client that made this tool call.

    Handshake sessions are identified by the SDK's connection object (its session id is the one
    the SDK minted and checked for this very connection); the connection's teardown (DELETE, the
    transport closing, the SDK's idle timeout) ends the session. mcp 2.3 has no public accessor
    for the connection from a tool, hence ``_connection``; if it ever goes away, this falls
    through to the token check and refuses, never trusts a header.
    """
    request = ctx.request_context.request
    if request is None:  # stdio, or an in-process client
        return await registry.get(LOCAL_SESSION)
    owner = client_of(request.scope.get("user"))
    connection = getattr(ctx.request_context.session, "_connection", None)
    session_id = getattr(connection, "session_id", None)
    if connection is not None and session_id:
        key = mcp_key(session_id)
        if not connection.state.get("faea.hooked"):
            connection.state["faea.hooked"] = True
            connection.exit_stack.callback(registry.end_soon, key, "its MCP session ended", False)
        return await registry.get(key, owner)
    return await registry.get(registry.resolve_token(request.headers.get(SESSION_HEADER), owner), owner)
