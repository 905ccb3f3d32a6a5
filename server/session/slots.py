"""A server's simulator slots, and each client's share of them (docs/security.md, *Fair shares*).

A slot is a running simulator (a process each: ``--max-sessions`` is a memory cap). It is taken when a
session's simulator starts and given back when it stops. A bearer client (a token line) runs at most
`client_slots` simulators at once (``--max-client-slots``; by default, with tokens, one fewer than
there are slots), so that one client cannot hold them all while another asks. Without tokens every
local client is one client, and only the pool's size applies.

A session whose client dropped its event stream and went quiet is *detached*: its slot may be reclaimed
for another session (of anyone, when the pool is full; of the same client, when that client is at its
share) once it has been detached `RECLAIM_AFTER_S`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING

import anyio

from faea.server.session.errors import SessionError

if TYPE_CHECKING:
    from faea.server.session.session import SimSession

CLIENT_SHARE = 0.25  # of each session pool, at most, per bearer client (`faea.server.http.limits`)
RECLAIM_AFTER_S = 2.0  # a dropped event stream may come back: clients reconnect after about 1 s
SLOT_WAIT_S = 1.0  # how long a call waits for a slot that is being freed before it is refused
RECLAIMED = (
    "its client dropped its event stream without ending the session (no DELETE), and its simulator slot "
    "was given to another session"
)


def share_of(pool: int) -> int:
    """A client's share of a pool of `pool` sessions (at least one)."""
    return max(1, math.floor(pool * CLIENT_SHARE))


def default_client_slots(max_sessions: int, tokens: bool) -> int | None:
    """A client's share of `max_sessions` slots: with tokens, all but one (at least one); without, no cap."""
    return max(1, max_sessions - 1) if tokens else None


def reap_interval(idle_timeout: float) -> float:
    """How often the registry looks for idle sessions (`faea.server.session.registry`)."""
    return min(idle_timeout / 4, 30.0)


class Slots:
    """The slots of a registry: `detached` (session key -> when it detached) and `end(key, why)` are the
    registry's own; `how_to_end` says in a refusal how a client ends a session it no longer needs."""

    def __init__(
        self,
        max_sessions: int,
        client_slots: int | None,
        idle_timeout: float | None,
        detached: dict[str, float],
        end: Callable[[str, str], Awaitable[None]],
        how_to_end: str = "",
    ) -> None:
        self.max_sessions = max_sessions
        self.client_slots = client_slots
        self.idle_timeout = idle_timeout
        self.holders: set[SimSession] = set()  # sessions with a running simulator
        self._detached = detached
        self._end = end
        self.how_to_end = how_to_end
        self._lock = anyio.Lock()

    def held_by(self, owner: str | None) -> int:
        return sum(1 for session in self.holders if session.owner == owner)

    def _over_share(self, session: SimSession) -> bool:
        cap = self.client_slots
        return cap is not None and session.owner is not None and self.held_by(session.owner) >= cap

    async def acquire(self, session: SimSession) -> None:
        """Take a slot for `session`'s simulator; a detached session's slot is reclaimed if need be, else
        `SessionError` says which limit was hit and what to do (nothing is held then)."""
        # A session that has just ended (DELETE answered) may still be stopping its simulator:
        # wait a moment for that before refusing, and for a detached session to become reclaimable.
        give_up = time.monotonic() + SLOT_WAIT_S
        while True:
            async with self._lock:
                if session in self.holders:
                    return
                over_share = self._over_share(session)
                if not over_share and len(self.holders) < self.max_sessions:
                    self.holders.add(session)
                    return
                victim, ready_in = self._reclaimable(session.owner if over_share else None)
            if victim is not None and ready_in <= 0:
                await self._end(victim.id, RECLAIMED)
                continue
            if victim is not None:
                give_up = max(give_up, min(time.monotonic() + ready_in, time.monotonic() + RECLAIM_AFTER_S))
            if time.monotonic() >= give_up:
                raise SessionError(self._share_message() if over_share else self._full_message())
            await anyio.sleep(0.05)

    def release(self, session: SimSession) -> None:
        self.holders.discard(session)

    def _reclaimable(self, owner: str | None = None) -> tuple[SimSession | None, float]:
        """The longest-detached slot holder (of `owner`, when given) with no call since, and how soon it
        may be reclaimed."""
        best: tuple[SimSession, float] | None = None
        for session in self.holders:
            since = self._detached.get(session.id)
            if since is None or session.lock.locked() or session.last_active > since:
                continue
            if owner is not None and session.owner != owner:
                continue
            if best is None or since < best[1]:
                best = (session, since)
        if best is None:
            return None, math.inf
        return best[0], best[1] + RECLAIM_AFTER_S - time.monotonic()

    def _share_message(self) -> str:
        cap, n = self.client_slots, self.max_sessions
        return (
            f"this client already runs {cap} of this server's {n} simulators, its share (--max-client-slots {cap}: "
            "no client holds every slot while another may ask); this call started no simulator and holds no slot. "
            f"End a session of yours you no longer need ({self.how_to_end})" + self._wait_hint() + "."
        )

    def _full_message(self) -> str:
        n = self.max_sessions
        return (
            f"all {n} simulator slot(s) of this server are in use (--max-sessions {n}); this call started no "
            f"simulator and holds no slot. End a session you no longer need ({self.how_to_end})"
            + self._wait_hint()
            + "."
        )

    def _wait_hint(self) -> str:
        if self.idle_timeout is None or not self.holders:
            return ""
        now = time.monotonic()
        soonest = min(self.idle_timeout - (now - s.last_active) for s in self.holders)
        wait = math.ceil(max(soonest, 0.0) + reap_interval(self.idle_timeout))
        return (
            f", or call reset again in about {wait} s, when the longest-idle session times out "
            f"(--idle-timeout {self.idle_timeout:g} s)"
        )
