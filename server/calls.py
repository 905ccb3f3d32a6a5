"""What a session knows about the tool call in progress: whether its client cancelled it, what it did,
and what the client's next result carries: notices of the calls it cancelled, and the operator's notes.

A cancelled call still runs to its end on the server (`faea.server.tools._whole_call`); its client never
saw the result, so the next result of the session lists it under ``cancelled_calls`` (docs/tools.md).
An operator's note (`faea.server.live`) goes out once, in the next result, under ``operator_notes``;
one delivered in the result of a call its client cancelled goes out again in the next.
"""

from __future__ import annotations

from typing import Any


class CallState:
    def __init__(self) -> None:
        self.interrupted = False  # the client cancelled the call in progress
        self.summary: dict[str, Any] = {}  # what the call in progress did (for its notice if cancelled)
        self._notices: list[dict[str, Any]] = []  # for the next result
        self._notes: list[str] = []  # the operator's, for the next result
        self.delivered: list[str] = []  # the notes the call in progress carries
        self.notes_delivered = 0

    @property
    def pending_notes(self) -> list[str]:
        return list(self._notes)

    def add_note(self, text: str) -> None:
        self._notes.append(text)

    def begin(self) -> None:
        self.interrupted = False
        self.summary = {}
        self.delivered = []

    def ended(self, tool: str, completed: bool) -> bool:
        """The call is over (logged); True when its client had cancelled it, whose next result is told."""
        if self.interrupted:
            self._notices.append({"tool": tool, "completed": completed, **self.summary})
            self._notes[:0], self.delivered = self.delivered, []  # never seen: they go out again
        self.notes_delivered += len(self.delivered)
        return self.interrupted

    def told(self, result: dict[str, Any]) -> dict[str, Any]:
        """`result`, with the calls the client cancelled since its last result (``cancelled_calls``)."""
        if self._notices:
            result["cancelled_calls"], self._notices = self._notices, []
        if self._notes:
            result["operator_notes"] = self.delivered = self._notes
            self._notes = []
        return result
