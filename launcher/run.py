"""One agent run on one task: prompt, server, agent, verification, results.

The agent is Claude through the Claude Agent SDK (the real Claude Code CLI it bundles) with our
server attached over stdio; with no API key configured, the scripted agent runs instead, so the
main job always runs and the results say which agent ran. Success in meta.json is what the
server saw and what `faea replay` reproduces in a fresh simulator, never the agent's say-so.

A task folder holds: prompt.md, meta.json, episode.json and video.mp4 (of the successful try),
tool_calls.jsonl (every tool call, from the SDK hooks), transcript.jsonl (every message),
cli_stderr.log, and server/ (the server's own session folder and log).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import asdict, dataclass, field, is_dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

import anyio

from faea.agent_config import SERVER_NAME, AgentSettings, sdk_options, serve_args
from faea.prompts import PILOT_MAX_TRIES, render
from faea.server.session import write_json

AgentChoice = Literal["auto", "claude", "scripted"]
API_KEY_VARIABLES = ("ANTHROPIC_API_KEY", "ANTHROPIC_AUTH_TOKEN", "CLAUDE_CODE_OAUTH_TOKEN")
RESULT_SUMMARY_CHARS = 400


@dataclass(frozen=True)
class RunRequest:
    benchmark: str
    task: str
    seed: int = 0
    prompt: str = "baseline"
    settings: AgentSettings = field(default_factory=AgentSettings)
    agent: AgentChoice = "auto"


def task_folder(out_root: Path, request: RunRequest) -> Path:
    return out_root / request.benchmark / request.task.replace("/", "_") / f"seed-{request.seed}"


def fresh_folder(folder: Path) -> Path:
    """`folder`, or `folder-2`, `folder-3`, ... if it already holds something: never overwrite."""
    candidate, n = folder, 1
    while candidate.exists() and any(candidate.iterdir()):
        n += 1
        candidate = folder.with_name(f"{folder.name}-{n}")
    candidate.mkdir(parents=True, exist_ok=True)
    return candidate


def api_key_configured(env: dict[str, str] | None = None) -> bool:
    env = os.environ if env is None else env
    return any(env.get(name) for name in API_KEY_VARIABLES)


def _jsonable(value: Any) -> Any:
    if is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__name__, **{k: _jsonable(v) for k, v in asdict(value).items()}}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return repr(value)


class JsonLines:
    """Append-only JSON lines, flushed per line: a crash loses nothing already written."""

    def __init__(self, path: Path) -> None:
        self._file = open(path, "a")  # noqa: SIM115 - closed in close()

    def write(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(_jsonable(record)) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _summary(response: Any) -> str:
    text = response if isinstance(response, str) else json.dumps(_jsonable(response))
    return text if len(text) <= RESULT_SUMMARY_CHARS else text[: RESULT_SUMMARY_CHARS - 3] + "..."


async def _run_claude(request: RunRequest, folder: Path, prompt: str, server_argv: list[str]) -> dict[str, Any]:
    from claude_agent_sdk import ClaudeSDKClient, HookMatcher, ResultError, ResultMessage, SystemMessage

    calls = JsonLines(folder / "tool_calls.jsonl")
    transcript = JsonLines(folder / "transcript.jsonl")
    stderr_log = open(folder / "cli_stderr.log", "a")  # noqa: SIM115
    started: dict[str, float] = {}
    counts = {"tool_calls": 0, "tool_errors": 0}

    async def before(hook: Any, tool_use_id: str | None, _context: Any) -> dict[str, Any]:
        started[hook["tool_use_id"]] = time.perf_counter()
        counts["tool_calls"] += 1
        calls.write(
            {
                "event": "call",
                "time": _now(),
                "tool": hook["tool_name"],
                "tool_use_id": hook["tool_use_id"],
                "input": hook["tool_input"],
            }
        )
        return {}

    async def after(hook: Any, tool_use_id: str | None, _context: Any) -> dict[str, Any]:
        failed = hook["hook_event_name"] == "PostToolUseFailure"
        counts["tool_errors"] += failed
        began = started.pop(hook["tool_use_id"], None)
        calls.write(
            {
                "event": "error" if failed else "result",
                "time": _now(),
                "tool": hook["tool_name"],
                "tool_use_id": hook["tool_use_id"],
                "result": _summary(hook["error"] if failed else hook["tool_response"]),
                "duration_ms": round((time.perf_counter() - began) * 1000, 1) if began else None,
            }
        )
        return {}

    hooks = {
        "PreToolUse": [HookMatcher(matcher="mcp__.*", hooks=[before])],
        "PostToolUse": [HookMatcher(matcher="mcp__.*", hooks=[after])],
        "PostToolUseFailure": [HookMatcher(matcher="mcp__.*", hooks=[after])],
    }
    options = sdk_options(
        request.settings, server_argv, cwd=folder, hooks=hooks, stderr=lambda line: stderr_log.write(line + "\n")
    )
    result: Any = None
    stop_reason = None
    limit = request.settings.time_limit_s
    try:
        with anyio.move_on_after(limit if limit is not None else float("inf")) as deadline:
            try:
                # The client, not `query()`: leaving its context always stops the CLI, also on break.
                async with ClaudeSDKClient(options) as client:
                    await client.query(prompt)
                    async for message in client.receive_response():
                        transcript.write({"time": _now(), "message": message})
                        if isinstance(message, ResultMessage):
                            result = message
                        elif isinstance(message, SystemMessage) and message.subtype == "init":
                            status = _server_status(message.data)
                            if status != "connected":  # an agent without its tools would only flail
                                stop_reason = f"server_failed_to_start ({status}; see server/ and cli_stderr.log)"
                                break
            except ResultError as exc:  # the CLI exits non-zero after an error result (turn or budget limit)
                if result is None:
                    stop_reason = _stop_reason(exc.subtype or "error")
        if deadline.cancelled_caught:
            stop_reason = "time_limit"
    finally:
        calls.close()
        transcript.close()
        stderr_log.close()
    if stop_reason is None:
        stop_reason = (
            "finished"
            if result is not None and result.subtype == "success"
            else (_stop_reason(result.subtype) if result is not None else "no_result")
        )
    usage = (result.usage or {}) if result is not None else {}
    return {
        "agent": "claude",
        "stop_reason": stop_reason,
        "turns": result.num_turns if result is not None else None,
        "tool_calls": counts["tool_calls"],
        "tool_errors": counts["tool_errors"],
        "input_tokens": usage.get("input_tokens"),
        "output_tokens": usage.get("output_tokens"),
        "cache_read_input_tokens": usage.get("cache_read_input_tokens"),
        "cost_usd": result.total_cost_usd if result is not None else None,
        "agent_result": result.result if result is not None else None,
    }


def _server_status(init: dict[str, Any]) -> str:
    for server in init.get("mcp_servers", []):
        if server.get("name") == SERVER_NAME:
            return str(server.get("status"))
    return "missing"


def describe_error(exc: BaseException) -> str:
    """The innermost message of an exception (task groups wrap the one that matters)."""
    while getattr(exc, "exceptions", None):  # an exception group (the builtin is 3.11+)
        exc = exc.exceptions[0]  # type: ignore[attr-defined]
    return f"{type(exc).__name__}: {exc}"


def _stop_reason(subtype: str) -> str:
    return {"error_max_turns": "turn_limit", "error_max_budget_usd": "budget_limit"}.get(subtype, subtype)


async def _run_scripted(request: RunRequest, server_argv: list[str]) -> dict[str, Any]:
    from mcp.client import Client
    from mcp.client.stdio import StdioServerParameters

    from faea.launcher.scripted import solve

    command, *args = server_argv
    async with Client(StdioServerParameters(command=command, args=args)) as client:
        report = await solve(client, request.benchmark, request.task, video=False)
    return {
        "agent": "scripted",
        "stop_reason": "finished",
        "turns": None,
        "tool_calls": report["tool_calls"],
        "tool_errors": 0,
        "input_tokens": 0,
        "output_tokens": 0,
        "cost_usd": 0.0,
    }


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def choose_agent(choice: AgentChoice) -> tuple[str, str | None]:
    """The agent to run and, when falling back, why."""
    if choice == "auto":
        if api_key_configured():
            return "claude", None
        return "scripted", f"no API key configured ({' / '.join(API_KEY_VARIABLES)}): running the scripted agent"
    return choice, None


async def run_task(request: RunRequest, folder: Path, on_notice: Any = print) -> dict[str, Any]:
    """Run one agent session on one task into `folder` (empty or new); returns meta.json's content."""
    agent, notice = choose_agent(request.agent)
    if notice:
        on_notice(notice)
    folder.mkdir(parents=True, exist_ok=True)
    max_tries = PILOT_MAX_TRIES if request.prompt == "pilot" else request.settings.max_tries
    prompt = render(
        request.prompt,
        task_description=_instruction(request.benchmark, request.task),
        benchmark=request.benchmark,
        task_id=request.task,
        max_tries=max_tries,
    )
    (folder / "prompt.md").write_text(prompt)
    server_dir = folder / "server"
    server_argv = serve_args(
        request.benchmark, request.task, seed=request.seed, session_dir=server_dir, max_tries=max_tries, agent=agent
    )
    meta: dict[str, Any] = {
        "benchmark": request.benchmark,
        "task": request.task,
        "seed": request.seed,
        "prompt": request.prompt,
        "model": request.settings.model if agent == "claude" else None,
        "agent": agent,
        "finished": False,
        "started_at": _now(),
    }
    write_json(folder / "meta.json", meta)
    wall = time.perf_counter()
    try:
        if agent == "claude":
            outcome = await _run_claude(request, folder, prompt, server_argv)
        else:
            outcome = await _run_scripted(request, server_argv)
            # No SDK hooks without the SDK: the server's own log is this run's tool-call log.
            shutil.copyfile(server_dir / "tool_calls.jsonl", folder / "tool_calls.jsonl")
    except BaseException as exc:  # interrupted or failed: say so, keep what exists
        meta.update(
            stop_reason="interrupted"
            if isinstance(exc, KeyboardInterrupt | anyio.get_cancelled_exc_class())
            else f"error: {describe_error(exc)}",
            wall_s=round(time.perf_counter() - wall, 2),
        )
        with anyio.CancelScope(shield=True):
            meta.update(_verify(folder, server_dir))
        write_json(folder / "meta.json", meta)
        raise
    meta.update(outcome)
    meta["wall_s"] = round(time.perf_counter() - wall, 2)
    meta.update(_verify(folder, server_dir))
    meta["finished"] = True
    meta["finished_at"] = _now()
    write_json(folder / "meta.json", meta)
    return meta


def _verify(folder: Path, server_dir: Path) -> dict[str, Any]:
    """Success as the server recorded it, confirmed by replaying the episode in a fresh simulator."""
    from faea.server.replay import load_episode, replay

    server_meta_path = server_dir / "meta.json"
    if not server_meta_path.exists():
        return {
            "success": False,
            "server_success": None,
            "replay_success": None,
            "num_tries": 0,
            "note": "the server wrote no meta.json (did it start?); see cli_stderr.log",
        }
    server_meta = json.loads(server_meta_path.read_text())
    if "num_tries" not in server_meta:
        return {
            "success": False,
            "server_success": None,
            "replay_success": None,
            "num_tries": 0,
            "note": f"{server_meta_path} was not written by this run's server",
        }
    verified: dict[str, Any] = {
        "server_success": server_meta["success"],
        "num_tries": server_meta["num_tries"],
        "tries_to_success": server_meta["tries_to_success"],
        "steps": server_meta["steps"],
        "server_tool_calls": server_meta["tool_calls"],
        "simulator_crashes": server_meta["simulator_crashes"],
        "replay_success": None,
    }
    episode_path = server_dir / "episode.json"
    if server_meta["success"] and episode_path.exists():
        shutil.copyfile(episode_path, folder / "episode.json")
        report = replay(load_episode(episode_path), video=folder / "video.mp4")
        verified["replay_success"] = report["success"]
        verified["video"] = "video.mp4"
    verified["success"] = bool(server_meta["success"] and verified["replay_success"])
    return verified


def _instruction(benchmark: str, task: str) -> str:
    from faea.adapters.base import find_task
    from faea.adapters.registry import get_benchmark

    return find_task(get_benchmark(benchmark).tasks(), task, benchmark).instruction
