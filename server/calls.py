"""What a session knows about the tool call in progress: whether its client cancelled it, what it did,
and the notices the client's next result carries about the calls it cancelled.

A cancelled call still runs to its end on the server (`faea.server.tools._whole_call`); its client never
saw the result, so the next result of the session lists it under ``cancelled_calls`` (docs/tools.md).
"""

from __future__ import annotations

from typing import Any


class CallState:
    def __init__(self) -> None:
        self.interrupted = False  # the client cancelled the call in progress
        self.summary: dict[str, Any] = {}  # what the call in progress did (for its notice if cancelled)
        self._notices: list[dict[str, Any]] = []  # for the next result

    def begin(self) -> None:
        self.interrupted = False
        self.summary = {}

    def ended(self, tool: str, completed: bool) -> bool:
        """The call is over (logged); True when its client had cancelled it, whose next result is told."""
        if self.interrupted:
            self._notices.append({"tool": tool, "completed": completed, **self.summary})
        return self.interrupted

    def told(self, result: dict[str, Any]) -> dict[str, Any]:
        """`result`, with the calls the client cancelled since its last result (``cancelled_calls``)."""
        if self._notices:
            result["cancelled_calls"], self._notices = self._notices, []
        return result
