"""Every session this server process's live view shows (`LiveHub`): one `SessionLive` each
(`faea.server.live.session_live`: what a person watching a session sees and steers)."""

from __future__ import annotations

import sys

import anyio

from faea.server.files import capped
from faea.server.live.session_live import SessionLive
from faea.server.session.session import SimSession

MAX_SESSIONS = 200  # sessions the page lists (beyond it, the oldest that ended are dropped)


class LiveHub:
    """Every session of this server process the view shows, live ones and those that ended."""

    def __init__(self) -> None:
        self.sessions: dict[str, SessionLive] = {}
        self.url: str | None = None  # where the page is served, once it is
        self._by_session: dict[int, SessionLive] = {}

    def of(self, session: SimSession) -> SessionLive:
        live = self._by_session.get(id(session))
        if live is None or live.session is not session:
            config = session.config
            title = {"benchmark": config.benchmark, "task": session.task_id, "seed": config.seed}
            live = SessionLive(session, title)
            self._by_session[id(session)] = live
            self.sessions[live.id] = live
            ended = [key for key, other in self.sessions.items() if not other.live]
            for key in ended[: max(0, len(self.sessions) - MAX_SESSIONS)]:  # the oldest ended ones go first
                del self.sessions[key]
            self._by_session = {k: v for k, v in self._by_session.items() if v.id in self.sessions}
        return live

    def get(self, session_id: str | None) -> SessionLive:
        if session_id is None:
            live = [s for s in self.sessions.values() if s.live] or list(self.sessions.values())
            if not live:
                raise LookupError("no session has made a tool call yet")
            return live[-1]
        try:
            return self.sessions[session_id]
        except KeyError:
            valid = ", ".join(self.sessions) or "none yet"
            raise LookupError(f"no session {capped(session_id, 40)!r}; sessions: {valid}") from None

    async def refresh_forever(self, interval: float = 0.1) -> None:
        """Bring idle, watched sessions' frames up to date, for the server's lifetime (a failure costs a
        frame, never the server)."""
        while True:
            for live in list(self.sessions.values()):
                try:
                    await live.refresh_frame()
                except Exception as exc:
                    print(f"live view: no frame for session {live.id}: {exc!r}", file=sys.stderr)
            await anyio.sleep(interval)
