"""A session's tool-call log: one JSON line per call, whole results, flushed as written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from faea.server.files import JsonLines, capped, capped_value, digest, now


class CallLog:
    """``tool_calls.jsonl``: time, session (a digest, never the id), tool, arguments, result, duration, error,
    ``cancelled: true`` for a call its client cancelled, and ``operator_notes`` for one that carried notes.

    Results are kept whole (text; an image is described by its size), so a log can grade a run.
    Arguments and errors echo what a client sent, capped (`faea.server.files.ECHO_LIMIT`).
    """

    def __init__(self, path: Path, session_id: str, keep_until_opened: int | None = None) -> None:
        """`keep_until_opened`: hold up to that many records in memory until `open` (the file is not
        made before); None opens the file now."""
        self.path = path
        self._lines: JsonLines | None = None
        self._early: list[dict[str, Any]] = []
        self._keep = keep_until_opened or 0
        self._session = digest(session_id)
        self.count = 0
        if keep_until_opened is None:
            self.open()

    @property
    def opened(self) -> bool:
        return self._lines is not None

    def open(self) -> None:
        """Create the file: the records held so far first (and how many were not kept), then as they come."""
        if self._lines is not None:
            return
        self._lines = JsonLines(self.path)
        for record in self._early:
            self._lines.write(record)
        if self.count > len(self._early):
            self._lines.write({"time": now(), "session": self._session, "dropped_calls": self.count - len(self._early)})
        self._early = []

    def write(
        self,
        tool: str,
        arguments: dict[str, Any],
        result: str | None,
        duration_s: float,
        error: str | None,
        cancelled: bool = False,
        notes: list[str] | None = None,
    ) -> None:
        """One call; `cancelled`: its client gave up on it (it still ran to its end, and counts); `notes`:
        the operator's notes its result carried (`faea.server.live`)."""
        self.count += 1
        record = {
            "time": now(),
            "session": self._session,
            "tool": tool,
            "arguments": capped_value(arguments),
            "result": result,
            "duration_ms": round(duration_s * 1000, 2),
            "error": None if error is None else capped(error, 2000),
        }
        if cancelled:
            record["cancelled"] = True
        if notes:
            record["operator_notes"] = [capped(note, 2000) for note in notes]
        if self._lines is not None:
            self._lines.write(record)
        elif len(self._early) < self._keep:
            self._early.append(record)

    def close(self) -> None:
        if self._lines is not None:
            self._lines.close()
