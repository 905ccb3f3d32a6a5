"""What a session knows about the tool call in progress: whether its client cancelled it, what it did,
and what the client's next result carries: notices of the calls it cancelled, and the operator's notes.

A cancelled call still runs to its end on the server (`faea.server.mcp.tool_calls._whole_call`); its client
never saw the result, so the next result of the session lists it under ``cancelled_calls``
(docs/tools.md). An operator's note (`faea.server.live`) goes out once, in the next result, under
``operator_notes``. What a cancelled call's result carried (notes, and notices of calls cancelled before
it) goes out again in the next one: nothing told is lost to a result its client never read.

A client that cancels a call after its result was sent (MCP's own race: the cancel arrives late) never
read that result either: `unread` puts back what it carried, when the cancel arrives.

Notes are bounded: at most `MAX_PENDING_NOTES` wait at once (a further one is refused, never dropped),
and one call's results carry at most `NOTE_CHARS_PER_CALL` characters of them (the rest wait for the
next call), so a result never grows past what MCP clients accept.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

from faea.contract.errors import FaeaError

MAX_PENDING_NOTES = 50
NOTE_CHARS_PER_CALL = 16_000
RECENT_CALLS = 16  # ended calls whose late cancel can still put back what their result carried


class NotesFull(FaeaError):
    """The session already holds `MAX_PENDING_NOTES` notes its agent has not been given."""


class CallState:
    def __init__(self) -> None:
        self.interrupted = False  # the client cancelled the call in progress
        self.summary: dict[str, Any] = {}  # what the call in progress did (for its notice if cancelled)
        self._notices: list[dict[str, Any]] = []  # for the next result
        self._notes: list[str] = []  # the operator's, for the next result
        self.delivered: list[str] = []  # the notes the call in progress carries
        self._notices_told: list[dict[str, Any]] = []  # the notices the call in progress carries
        self._note_chars = 0  # characters of notes the call in progress carries
        self.notes_delivered = 0
        self._request: str | None = None  # the MCP request id of the call in progress
        self._recent: OrderedDict[str, tuple[list[str], list[dict[str, Any]]]] = OrderedDict()

    @property
    def pending_notes(self) -> list[str]:
        return list(self._notes)

    def add_note(self, text: str) -> None:
        if len(self._notes) >= MAX_PENDING_NOTES:
            raise NotesFull(
                f"{MAX_PENDING_NOTES} notes already wait for this session's agent (it gets them with its next tool "
                "results); send this one once some have gone out"
            )
        self._notes.append(text)

    def begin(self, request_id: str | None = None) -> None:
        self._request = request_id
        self.interrupted = False
        self.summary = {}
        self.delivered = []
        self._notices_told = []
        self._note_chars = 0

    def ended(self, tool: str, completed: bool) -> bool:
        """The call is over (logged); True when its client had cancelled it, whose next result is told."""
        if self.interrupted:  # its client never read its result: what it told goes out again
            self._notices[:0] = self._notices_told
            self._notices.append({"tool": tool, "completed": completed, **self.summary})
            self._notes[:0] = self.delivered
            self.delivered, self._notices_told = [], []
        elif self._request is not None and (self.delivered or self._notices_told):
            self._recent[self._request] = (self.delivered, self._notices_told)
            while len(self._recent) > RECENT_CALLS:
                self._recent.popitem(last=False)
        self.notes_delivered += len(self.delivered)
        return self.interrupted

    def unread(self, request_id: str) -> bool:
        """The client cancelled call `request_id` after it had ended: it never read the result, so the notes
        and notices it carried go out again. False when that call carried none (or is not remembered)."""
        carried = self._recent.pop(request_id, None)
        if carried is None:
            return False
        notes, notices = carried
        self._notes[:0] = notes
        self._notices[:0] = notices
        self.notes_delivered -= len(notes)
        return True

    def told(self, result: dict[str, Any]) -> dict[str, Any]:
        """`result`, with the calls the client cancelled since its last result (``cancelled_calls``) and the
        operator's notes that fit in this call's share (``operator_notes``)."""
        if self._notices:
            result["cancelled_calls"], self._notices = self._notices, []
            self._notices_told += result["cancelled_calls"]
        taken = 0
        while taken < len(self._notes) and self._note_chars + len(self._notes[taken]) <= NOTE_CHARS_PER_CALL:
            self._note_chars += len(self._notes[taken])
            taken += 1
        if taken:
            result["operator_notes"], self._notes = self._notes[:taken], self._notes[taken:]
            self.delivered += result["operator_notes"]
        return result
