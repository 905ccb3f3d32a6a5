"""Driving Claude through the Claude Agent SDK (the real Claude Code CLI it bundles).

One call of `run_claude` is one agent session on one task: our server attached over stdio, the
prompt sent, every message kept in ``transcript.jsonl``, every tool call in ``tool_calls.jsonl``
(from the SDK's hooks), the CLI's stderr in ``cli_stderr.log``. It returns the session's outcome
(stop reason, turns, tool calls, tokens, cost) for meta.json.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import anyio

from faea.agent_config import SERVER_NAME, AgentSettings, sdk_options
from faea.server.files import JsonLines, now

# The launcher's tool-call log keeps results whole, as the server's does; past this a result is
# an image or a runaway, and a prefix is enough to grade it.
RESULT_CHARS = 20_000


class ToolCallHooks:
    """PreToolUse / PostToolUse / PostToolUseFailure hooks that log and count MCP tool calls."""

    def __init__(self, log: JsonLines) -> None:
        self.log = log
        self.calls = 0
        self.errors = 0
        self._started: dict[str, float] = {}

    async def before(self, hook: Any, _tool_use_id: str | None, _context: Any) -> dict[str, Any]:
        self._started[hook["tool_use_id"]] = time.perf_counter()
        self.calls += 1
        event = {"event": "call", "time": now(), "tool": hook["tool_name"], "tool_use_id": hook["tool_use_id"]}
        self.log.write({**event, "input": hook["tool_input"]})
        return {}

    async def after(self, hook: Any, _tool_use_id: str | None, _context: Any) -> dict[str, Any]:
        failed = hook["hook_event_name"] == "PostToolUseFailure"
        self.errors += failed
        began = self._started.pop(hook["tool_use_id"], None)
        result = hook["error"] if failed else hook["tool_response"]
        self.log.write(
            {
                "event": "error" if failed else "result",
                "time": now(),
                "tool": hook["tool_name"],
                "tool_use_id": hook["tool_use_id"],
                "result": _text(result),
                "duration_ms": round((time.perf_counter() - began) * 1000, 1) if began else None,
            }
        )
        return {}

    def matchers(self) -> dict[str, Any]:
        from claude_agent_sdk import HookMatcher

        return {
            "PreToolUse": [HookMatcher(matcher="mcp__.*", hooks=[self.before])],
            "PostToolUse": [HookMatcher(matcher="mcp__.*", hooks=[self.after])],
            "PostToolUseFailure": [HookMatcher(matcher="mcp__.*", hooks=[self.after])],
        }


def _text(response: Any) -> str:
    import json

    from faea.server.files import jsonable

    text = response if isinstance(response, str) else json.dumps(jsonable(response))
    return text if len(text) <= RESULT_CHARS else text[:RESULT_CHARS] + f"... ({len(text) - RESULT_CHARS} more)"


async def run_claude(settings: AgentSettings, folder: Path, prompt: str, server_argv: list[str]) -> dict[str, Any]:
    """One Claude session into `folder`; returns its outcome for meta.json."""
    hooks = ToolCallHooks(JsonLines(folder / "tool_calls.jsonl"))
    transcript = JsonLines(folder / "transcript.jsonl")
    with open(folder / "cli_stderr.log", "a") as stderr_log:
        options = sdk_options(
            settings, server_argv, cwd=folder, hooks=hooks.matchers(), stderr=lambda line: stderr_log.write(line + "\n")
        )
        try:
            result, stop_reason, model = await _converse(options, prompt, transcript, settings.time_limit_s)
        finally:
            hooks.log.close()
            transcript.close()
    usage = (result.usage or {}) if result is not None else {}
    used = sorted((result.model_usage or {}).keys()) if result is not None else []
    return {
        "agent": "claude",
        "model": model or (used[0] if used else settings.model),  # as the CLI reports it
        "model_requested": settings.model,  # None: the CLI's own default
        "models_used": used,
        "stop_reason": stop_reason,
        "turns": result.num_turns if result is not None else None,
        "tool_calls": hooks.calls,
        "tool_errors": hooks.errors,
        "input_tokens": usage.get("input_tokens"),
        "output_tokens": usage.get("output_tokens"),
        "cache_read_input_tokens": usage.get("cache_read_input_tokens"),
        "cost_usd": result.total_cost_usd if result is not None else None,
        "agent_result": result.result if result is not None else None,
        "host_error": host_error_of(result, stop_reason),
    }


async def _converse(
    options: Any, prompt: str, transcript: JsonLines, time_limit_s: float | None
) -> tuple[Any, str, str | None]:
    """Send the prompt and read the whole response; returns the result message, why it stopped, and the
    model the CLI says it runs (its init message)."""
    from claude_agent_sdk import ClaudeSDKClient, ResultError, ResultMessage, SystemMessage

    result: Any = None
    stop_reason = None
    model = None
    with anyio.move_on_after(time_limit_s if time_limit_s is not None else float("inf")) as deadline:
        try:
            # The client, not `query()`: leaving its context always stops the CLI, also on break.
            async with ClaudeSDKClient(options) as client:
                await client.query(prompt)
                async for message in client.receive_response():
                    transcript.write({"time": now(), "type": type(message).__name__, "message": message})
                    if isinstance(message, ResultMessage):
                        result = message
                    elif isinstance(message, SystemMessage) and message.subtype == "init":
                        model = message.data.get("model") if isinstance(message.data, dict) else None
                        status = _server_status(message.data)
                        if status != "connected":  # an agent without its tools would only flail
                            stop_reason = f"server_failed_to_start ({status}; see server/ and cli_stderr.log)"
                            break
        except ResultError as exc:  # the CLI exits non-zero after an error result (turn or budget limit)
            if result is None:
                stop_reason = stop_reason_of(exc.subtype or "error")
    if deadline.cancelled_caught:
        stop_reason = "time_limit"
    if stop_reason is None:
        if result is None:
            stop_reason = "no_result"
        else:
            stop_reason = "finished" if result.subtype == "success" else stop_reason_of(result.subtype)
            if result.subtype == "success" and result.is_error:  # the reply failed: no login, no model, ...
                stop_reason = "host_error"
    return result, stop_reason, model


def host_error_of(result: Any, stop_reason: str | None) -> str | None:
    """The CLI's own words when the model could not reply ("Not logged in · Please run /login", an API
    error), which it gives as the result text of an error result."""
    if stop_reason != "host_error" or result is None:
        return None
    return str(result.result or "the Claude Code CLI reported an error without a message")


def _server_status(init: dict[str, Any]) -> str:
    for server in init.get("mcp_servers", []):
        if server.get("name") == SERVER_NAME:
            return str(server.get("status"))
    return "missing"


def stop_reason_of(subtype: str) -> str:
    """The CLI's result subtype as a stop reason (``error_max_turns`` is ``turn_limit``, ...)."""
    return {"error_max_turns": "turn_limit", "error_max_budget_usd": "budget_limit"}.get(subtype, subtype)
