"""A session's tool-call log: one JSON line per call, whole results, flushed as written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from faea.server.files import JsonLines, capped, capped_value, digest, now


class CallLog:
    """``tool_calls.jsonl``: time, session (a digest, never the id), tool, arguments, result, duration, error.

    Results are kept whole (text; an image is described by its size), so a log can grade a run.
    Arguments and errors echo what a client sent, capped (`faea.server.files.ECHO_LIMIT`).
    """

    def __init__(self, path: Path, session_id: str) -> None:
        self._lines = JsonLines(path)
        self._session = digest(session_id)
        self.count = 0

    def write(
        self, tool: str, arguments: dict[str, Any], result: str | None, duration_s: float, error: str | None
    ) -> None:
        self.count += 1
        self._lines.write(
            {
                "time": now(),
                "session": self._session,
                "tool": tool,
                "arguments": capped_value(arguments),
                "result": result,
                "duration_ms": round(duration_s * 1000, 2),
                "error": None if error is None else capped(error, 2000),
            }
        )

    def close(self) -> None:
        self._lines.close()
