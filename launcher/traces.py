"""A run's traces as the audit reads them: the server's tool-call log, the SDK's, and the transcript.

`sim_calls` gives the simulator tool calls in order, numbered from 1 as the server logged them
(``server/tool_calls.jsonl`` of a `faea run` folder, or a session folder's own log; failing both,
the launcher's ``tool_calls.jsonl``). `transcript_events` gives what the model did besides: its
tool uses (coding tools included, which the launcher's log leaves out) and its texts, for every host.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from faea.launcher.hosts.transcript import NORMALIZED
from faea.server.files import RefusedFileError, UnreadableFileError, read_json_lines, read_json_object

_SIM_PREFIX = "mcp__sim__"


@dataclass(frozen=True)
class Call:
    """One simulator tool call, as the server logged it."""

    n: int
    tool: str
    arguments: dict[str, Any]
    result: dict[str, Any] | None
    error: str | None


def _lines(path: Path) -> Iterator[dict[str, Any]]:
    yield from read_log(path)[0]


def read_log(path: Path) -> tuple[list[dict[str, Any]], list[str]]:
    """A JSON-lines log's records, and what could not be read of it (which lines, or why none)."""
    if not path.exists():
        return [], []
    try:
        records, bad = read_json_lines(path)
    except RefusedFileError:
        raise
    except UnreadableFileError as exc:
        return [], [str(exc)]
    return records, [f"line {n} of {path.name} is not a JSON object" for n in bad]


def log_problems(folder: Path) -> list[str]:
    """What could not be read of a folder's tool-call log (the server's, or else the SDK hooks')."""
    path = _server_log(folder) or folder / "tool_calls.jsonl"
    return read_log(path)[1]


def _parsed(text: Any) -> dict[str, Any] | None:
    if not isinstance(text, str):
        return None
    try:
        value = json.loads(text.split("\n", 1)[0])  # get_obs logs its image sizes after the JSON
    except json.JSONDecodeError:
        return None
    return value if isinstance(value, dict) else None


def _server_log(folder: Path) -> Path | None:
    for candidate in (folder / "server" / "tool_calls.jsonl", folder / "tool_calls.jsonl"):
        first = next(_lines(candidate), None)
        if first is not None and "arguments" in first:  # the server's format, not the SDK hooks'
            return candidate
    return None


def sim_calls(folder: Path) -> list[Call]:
    """The simulator tool calls of a run or session folder, in order."""
    path = _server_log(folder)
    if path is not None:
        return [
            Call(n, r.get("tool", ""), r.get("arguments") or {}, _parsed(r.get("result")), r.get("error"))
            for n, r in enumerate(_lines(path), 1)
        ]
    calls, pending = [], {}  # the SDK hooks' log: a call event, then its result or error event
    for record in _lines(folder / "tool_calls.jsonl"):
        key = record.get("tool_use_id")
        if record.get("event") == "call":
            pending[key] = len(calls)
            calls.append(
                Call(
                    len(calls) + 1,
                    str(record.get("tool", "")).removeprefix(_SIM_PREFIX),
                    record.get("input") or {},
                    None,
                    None,
                )
            )
        elif key in pending:
            i = pending.pop(key)
            text = _hook_text(record.get("result"))
            failed = record.get("event") == "error"
            calls[i] = Call(
                calls[i].n,
                calls[i].tool,
                calls[i].arguments,
                None if failed else _parsed(text),
                text if failed else None,
            )
    return calls


def _hook_text(result: Any) -> str:
    """The text of an SDK hook's tool response (a JSON list of content blocks, or plain text)."""
    if isinstance(result, str):
        try:
            blocks = json.loads(result)
        except json.JSONDecodeError:
            return result
        if isinstance(blocks, list):
            return "".join(b.get("text", "") for b in blocks if isinstance(b, dict))
    return str(result)


def transcript_events(folder: Path) -> list[dict[str, Any]]:
    """The transcript's tool uses and texts, in order: {"kind": "tool"|"text"|"result", ...}; a tool's
    name is Claude's form for every host (``mcp__sim__step`` for ours, the bare name for the host's own).

    From the normalized transcript every host's run leaves (`faea.launcher.hosts.transcript`), or, in a
    folder from before it, from Claude's own messages."""
    if (folder / NORMALIZED).exists():
        return _normalized_events(folder / NORMALIZED)
    events: list[dict[str, Any]] = []
    uses = 0
    for n, record in enumerate(_lines(folder / "transcript.jsonl"), 1):
        message = record.get("message") or {}
        if record.get("type") == "ResultMessage" and isinstance(message.get("result"), str):
            events.append({"kind": "result", "message": n, "text": message["result"]})
            continue
        if record.get("type") != "AssistantMessage":
            continue
        for block in message.get("content") or []:
            if not isinstance(block, dict):
                continue
            if "name" in block and "input" in block:
                uses += 1
                events.append(
                    {"kind": "tool", "use": uses, "message": n, "name": block["name"], "input": block["input"]}
                )
            elif isinstance(block.get("text"), str):
                events.append({"kind": "text", "message": n, "text": block["text"]})
    return events


def _normalized_events(path: Path) -> list[dict[str, Any]]:
    events: list[dict[str, Any]] = []
    uses = 0
    for n, record in enumerate(_lines(path), 1):
        kind = record.get("kind")
        if kind == "tool_call":
            uses += 1
            server, tool = record.get("server"), str(record.get("tool", ""))
            name = f"mcp__{server}__{tool}" if server else tool
            events.append({"kind": "tool", "use": uses, "message": n, "name": name, "input": record.get("input") or {}})
        elif kind in ("text", "result") and isinstance(record.get("text"), str):
            events.append({"kind": kind, "message": n, "text": record["text"]})
    return events


def read_meta(folder: Path) -> dict[str, Any]:
    """A folder's meta.json, or {} when it has none (or a broken one)."""
    try:
        return read_json_object(folder / "meta.json")
    except RefusedFileError:
        raise
    except UnreadableFileError:
        return {}


def read_server_meta(folder: Path) -> dict[str, Any]:
    """The server's meta.json of a run folder (``server/``), or the folder's own for a session folder."""
    nested = read_meta(folder / "server")
    return nested if nested else read_meta(folder)
