"""One transcript format for every host: ``transcript.normalized.jsonl``, beside the host's own.

Each line is one thing the session did, in order:

* ``{"kind": "text", "turn": N, "text": ...}``: the model's text;
* ``{"kind": "tool_call", "turn": N, "id": ..., "server": "sim" | null, "tool": ..., "input": {...}}``:
  a tool the model called (``server`` null: one of the host's own tools, a coding tool);
* ``{"kind": "tool_result", "turn": N, "id": ..., "is_error": bool, "text": ...}``: what came back;
* ``{"kind": "result", "text": ...}``: the session's final answer; ``{"kind": "error", "text": ...}``:
  what the host said went wrong.

A turn is one reply of the model: it begins where model output (text or a tool call) follows the
prompt or a tool result, so parallel tool calls share their turn. `SessionRecord` writes it, and, for
the CLI hosts, the launcher's tool-call log (``tool_calls.jsonl``) in the format the SDK hooks write
for Claude (`faea.launcher.claude.ToolCallHooks`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from faea.agent_config import SERVER_NAME
from faea.server.files import JsonLines, now

NORMALIZED = "transcript.normalized.jsonl"
# Tool results are kept whole up to this (as in the launcher's tool-call log); past it, a prefix.
RESULT_CHARS = 20_000


def capped_result(text: str) -> str:
    return text if len(text) <= RESULT_CHARS else text[:RESULT_CHARS] + f"... ({len(text) - RESULT_CHARS} more)"


class SessionRecord:
    """The normalized transcript of one session (and, with `tool_log`, its tool-call log), with the
    counts meta.json takes: turns, tool calls, tool errors."""

    def __init__(self, folder: Path, tool_log: bool = True) -> None:
        self.normalized = JsonLines(folder / NORMALIZED)
        self.tool_log = JsonLines(folder / "tool_calls.jsonl") if tool_log else None
        self.turns = self.tool_calls = self.tool_errors = 0
        self._in_reply = False
        self._open: dict[str, tuple[str, float]] = {}  # call id -> (full tool name, start time)

    def past_turn_limit(self, max_turns: int | None) -> bool:
        """Whether model output now would begin a turn past `max_turns` (a new reply after a tool result)."""
        return max_turns is not None and self.turns >= max_turns and not self._in_reply

    def outcome(self, tokens: dict[str, Any], **host: Any) -> dict[str, Any]:
        """meta.json's outcome of a CLI host that reports tokens, not cost: the counts, `tokens`
        (input_tokens, output_tokens, cache_read_input_tokens) and what the host says (`host`)."""
        counts = {"turns": self.turns, "tool_calls": self.tool_calls, "tool_errors": self.tool_errors}
        return {**host, **counts, **tokens, "cost_usd": None, "cost_reported": False}

    def _model_output(self) -> int:
        if not self._in_reply:
            self.turns += 1
            self._in_reply = True
        return self.turns

    def text(self, text: str) -> None:
        if text:
            self.normalized.write({"kind": "text", "turn": self._model_output(), "text": text})

    def tool_call(self, call_id: str, server: str | None, tool: str, arguments: Any) -> None:
        turn = self._model_output()
        self.tool_calls += 1
        self.normalized.write(
            {"kind": "tool_call", "turn": turn, "id": call_id, "server": server, "tool": tool, "input": arguments}
        )
        full = f"mcp__{server}__{tool}" if server else tool
        self._open[call_id] = (full, time.perf_counter())
        if self.tool_log is not None and server == SERVER_NAME:
            self.tool_log.write(
                {"event": "call", "time": now(), "tool": full, "tool_use_id": call_id, "input": arguments}
            )

    def tool_result(self, call_id: str, text: str, is_error: bool) -> None:
        self._in_reply = False
        self.tool_errors += is_error
        text = capped_result(text)
        self.normalized.write(
            {"kind": "tool_result", "turn": self.turns, "id": call_id, "is_error": is_error, "text": text}
        )
        full, began = self._open.pop(call_id, ("", time.perf_counter()))
        if self.tool_log is not None and full.startswith(f"mcp__{SERVER_NAME}__"):
            self.tool_log.write(
                {
                    "event": "error" if is_error else "result",
                    "time": now(),
                    "tool": full,
                    "tool_use_id": call_id,
                    "result": text,
                    "duration_ms": round((time.perf_counter() - began) * 1000, 1),
                }
            )

    def result(self, text: str) -> None:
        self.normalized.write({"kind": "result", "text": text})

    def error(self, text: str) -> None:
        self.normalized.write({"kind": "error", "text": text})

    def close(self) -> None:
        self.normalized.close()
        if self.tool_log is not None:
            self.tool_log.close()
