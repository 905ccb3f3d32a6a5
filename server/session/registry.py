"""Which `SimSession` a tool call belongs to, and the simulator slots (the lifespan: `faea.server.mcp.lifespan`).

Identity. stdio serves exactly one session per process (`LOCAL_SESSION`). Over streamable HTTP a
simulator is reachable only through a session the server minted, never through a name the
client picks:

* the 2025-11-25 handshake protocol: the SDK's own session (``mcp-session-id``, minted with 256
  random bits by `faea.server.http.transport`, checked by the SDK on every request and bound to the
  bearer token that opened it). A tool reads it from the SDK's connection object, not from a
  header, so a request on another protocol path cannot borrow it;
* the stateless protocol (2026-07-28), which has no session: the client asks for a session token
  (``POST /mcp/sessions``, see docs/security.md) and sends it as ``x-faea-session`` with every
  request. A token this server did not issue, or issued to another bearer token, is refused.

Slots. A slot is a running simulator (a process each: ``--max-sessions`` is a memory cap). It is
taken when a simulator starts and given back when it stops: on DELETE, when the transport
session ends, when the session idles out, when the simulator dies. A call that starts no
simulator holds nothing. A session whose client dropped its event stream and went quiet (a
one-shot client that exits without DELETE) is *detached*: its slot goes to the next session that
needs one, and it is closed after `DETACHED_GRACE_S` in any case.
"""

from __future__ import annotations

import secrets
import time
from collections import OrderedDict
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Protocol

import anyio
from anyio.abc import TaskGroup

from faea.server.session.session import ServerConfig, SessionError, SimSession
from faea.server.session.slots import Slots, reap_interval
from faea.server.session.tokens import SESSION_HEADER, SESSIONS_PATH, PoolExhausted, SessionTokens, token_key
from faea.server.worker.handle import CANCEL_GRACE_S
from faea.server.worker.pool import COLD, WorkerSource

# What the faces import from here: the registry, and the names of its sessions and their sources.
__all__ = [
    "COLD",
    "LOCAL_SESSION",
    "SESSIONS_PATH",
    "SESSION_HEADER",
    "PoolExhausted",
    "SessionRegistry",
    "WorkerSource",
]


class LiveView(Protocol):
    """What the live view keeps of each session a call touches (`faea.server.live.hub.LiveHub`)."""

    def of(self, session: SimSession) -> Any: ...


LOCAL_SESSION = "local"
DETACHED_GRACE_S = 60.0
MAX_ENDED = 1024  # sessions remembered as ended, to tell their client why

HOW_TO_END = (
    f"an MCP client's close sends DELETE; a stateless client sends DELETE {SESSIONS_PATH} with its "
    f"{SESSION_HEADER} header"
)
DETACHED = f"its client dropped its event stream without ending the session and was gone for {DETACHED_GRACE_S:g} s"


def mcp_key(session_id: str) -> str:
    return f"mcp:{session_id}"


class SessionRegistry:
    """The live sessions, their simulator slots, and the stateless session tokens.

    `workers` gives sessions their simulator processes (`faea.server.worker.pool`: fresh ones by default;
    a batch running the server in process passes its warm pool); `client_slots` caps the simulators one
    bearer client runs at once (`faea.server.session.slots`; None: no cap).
    """

    def __init__(
        self,
        config: ServerConfig,
        max_sessions: int,
        idle_timeout: float | None,
        workers: WorkerSource = COLD,
        client_slots: int | None = None,
    ) -> None:
        self.config = config
        self.workers = workers
        self.max_sessions = max_sessions
        self.idle_timeout = idle_timeout
        self._sessions: dict[str, SimSession] = {}
        self.tokens = SessionTokens(idle_timeout)
        self._ended: OrderedDict[str, str] = OrderedDict()  # key -> why, for the client's next call
        self._streams: dict[str, int] = {}  # open event streams per session
        self._detached: dict[str, float] = {}  # key -> when its last event stream closed
        self.slots = Slots(max_sessions, client_slots, idle_timeout, self._detached, self.end, HOW_TO_END)
        self._lock = anyio.Lock()
        self._tasks: TaskGroup | None = None
        # Ends the SDK's own session of a handshake key (the HTTP transport sets it): a session
        # ended here then answers 404, and an MCP client starts a new one, as the spec says.
        self.close_transport: Callable[[str], Awaitable[None]] | None = None
        self.live: LiveView | None = None  # what the live view shows of the sessions, when one is served
        self.verifier: Any = None  # the HTTP transport's bearer tokens: each sees its own sessions on the view

    def _out_dir(self) -> Path:
        if self.config.session_dir is not None:
            return self.config.session_dir
        stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
        slug = self.config.task.replace("/", "_")
        return self.config.out_root / f"{self.config.benchmark}-{slug}-{stamp}-{secrets.token_hex(3)}"

    async def get(self, key: str, owner: str | None = None) -> SimSession:
        """The session for an authenticated key (made on its first call, for the bearer client `owner`; it
        holds no slot yet)."""
        async with self._lock:
            if key in self._ended:
                raise SessionError(f"this session has ended: {self._ended[key]}. Open a new session.")
            session = self._sessions.get(key)
            if session is None:
                # stdio's one session is named anew in every process: logs of two processes never share an id.
                name = f"{LOCAL_SESSION}:{secrets.token_hex(16)}" if key == LOCAL_SESSION else key
                session = SimSession(self.config, name, self._out_dir(), slots=self, workers=self.workers)
                session.owner = owner
                self._sessions[key] = session
            session.last_active = time.monotonic()
            return session

    def find(self, key: str) -> SimSession | None:
        """The live session of `key`, if there is one (none is made)."""
        return self._sessions.get(key)

    # --- slots (`faea.server.session.slots`) ----------------------------------------------------------------

    async def acquire(self, session: SimSession) -> None:
        """Take a slot for `session`'s simulator (`Slots.acquire`)."""
        await self.slots.acquire(session)

    def release(self, session: SimSession) -> None:
        self.slots.release(session)

    @property
    def slots_in_use(self) -> int:
        return len(self.slots.holders)

    def ended_reason(self, key: str) -> str | None:
        """Why the session of `key` was ended by the server, if it is remembered."""
        return self._ended.get(key)

    # --- stateless session tokens (`faea.server.session.tokens`) -----------------------------

    def issue(self, owner: str | None, client: str | None = None) -> str:
        """A new session token for a stateless client, bound to its bearer client `owner` (`SessionTokens.issue`)."""
        return self.tokens.issue(owner, client)

    def resolve_token(self, token: str | None, owner: str | None) -> str:
        """The session key of a stateless request's token; refused unless this server issued it to `owner`."""
        return self.tokens.resolve(token, owner, self._ended)

    async def revoke(self, token: str | None, owner: str | None) -> bool:
        """End a stateless session (DELETE /mcp/sessions); False if the token is not `owner`'s."""
        if token is None or not self.tokens.owned_by(token, owner):
            return False
        await self.end(token_key(token), "ended with DELETE", remember=False)
        return True

    # --- event streams (handshake sessions) ----------------------------------------------------

    def stream_opened(self, session_id: str) -> None:
        key = mcp_key(session_id)
        self._streams[key] = self._streams.get(key, 0) + 1
        self._detached.pop(key, None)

    def stream_closed(self, session_id: str) -> None:
        key = mcp_key(session_id)
        left = self._streams.pop(key, 1) - 1
        if left > 0:
            self._streams[key] = left
        else:  # bounded: one entry per SDK session that had a stream, until it ends or reconnects
            self._detached[key] = time.monotonic()

    # --- ending sessions -----------------------------------------------------------------------

    async def end(self, key: str, why: str, remember: bool = True) -> None:
        """End a session: its simulator stops, its files are saved, its slot is free.

        `remember` keeps the reason, so that the session's client is told on its next call (a tool
        call, or an HTTP request on its ended handshake session). Without it (the transport session
        itself is gone), a live session is forgotten; a reason the server gave when it ended it stays.
        """
        async with self._lock:
            session = self._take(key, why, remember)
        await self._finish(key, session, remember)

    def _take(self, key: str, why: str, remember: bool) -> SimSession | None:
        """Remove a session from the registry (the caller holds `_lock`): no one else can end it now."""
        session = self._sessions.pop(key, None)
        self._detached.pop(key, None)
        if key.startswith("token:"):
            self.tokens.forget(key.removeprefix("token:"))
        if remember and session is not None:
            self._ended[key] = why
            while len(self._ended) > MAX_ENDED:
                self._ended.popitem(last=False)
        elif session is not None:  # ended by its transport: a reason the server gave before stays
            self._ended.pop(key, None)
        return session

    async def _finish(self, key: str, session: SimSession | None, remember: bool) -> None:
        if session is not None:
            await self._close(session)
        if remember and key.startswith("mcp:") and self.close_transport is not None:
            await self.close_transport(key.removeprefix("mcp:"))

    def end_soon(self, key: str, why: str, remember: bool = True) -> None:
        """`end`, from synchronous code (an SDK connection's teardown): it runs in the background."""
        if self._tasks is not None:
            self._tasks.start_soon(self.end, key, why, remember)

    async def _close(self, session: SimSession, wait: float | None = None) -> None:
        """Close once the call in progress (if any) is over; a stuck one is cut off after `wait` seconds
        (default: its step timeout and a margin)."""
        with anyio.CancelScope(shield=True):
            acquired = False
            with anyio.move_on_after(self.config.step_timeout + 5.0 if wait is None else wait):
                await session.lock.acquire()
                acquired = True
            try:
                await session.close()
            finally:
                if acquired:
                    session.lock.release()

    async def reap(self) -> list[str]:
        """End sessions idle past the timeout or detached past the grace (never one running a call)."""
        now = time.monotonic()
        async with self._lock:
            quiet = {k: s for k, s in self._sessions.items() if not s.lock.locked()}
            idle = [
                k for k, s in quiet.items() if self.idle_timeout is not None and now - s.last_active > self.idle_timeout
            ]
            gone = [
                k
                for k, since in self._detached.items()
                if k not in idle
                and (k in quiet or k not in self._sessions)
                and now - max(since, quiet[k].last_active if k in quiet else since) > DETACHED_GRACE_S
            ]
            if self.idle_timeout is not None:  # tokens issued but never used
                self.tokens.expire(now - self.idle_timeout, in_use=set(self._sessions))
            # Taken while the lock is held: a reaper running alongside (the background one, while an
            # explicit reap is still closing) finds them gone instead of closing them a second time
            # and returning before their slots are free.
            why = f"it was idle for more than {self.idle_timeout:g} s (--idle-timeout)" if idle else ""
            taken = [(key, self._take(key, why, True)) for key in idle]
            taken += [(key, self._take(key, DETACHED, True)) for key in gone]
        for key, session in taken:
            await self._finish(key, session, True)
        return idle + gone

    async def reap_forever(self, interval: float) -> None:
        while True:
            await anyio.sleep(interval)
            await self.reap()

    async def close_all(self) -> None:
        """End every session now (the server is stopping): a running step is stopped at its next control
        step and logged with what it ran, then each session saves its files."""
        async with self._lock:
            sessions, self._sessions = list(self._sessions.values()), {}
        for session in sessions:
            session.interrupt()
        for session in sessions:
            await self._close(session, wait=CANCEL_GRACE_S + 1.0)

    @asynccontextmanager
    async def running(self) -> AsyncIterator[SessionRegistry]:
        """The registry's background work (the reaper, sessions ending) for the server's lifetime."""
        async with anyio.create_task_group() as tasks:
            self._tasks = tasks
            if self.idle_timeout is not None:
                tasks.start_soon(self.reap_forever, reap_interval(self.idle_timeout))
            try:
                yield self
            finally:
                self._tasks = None
                tasks.cancel_scope.cancel()
                # Shielded: inside the cancelled task group, close_all's first await (its lock) would
                # be cancelled and leave every session (its worker, its recording, its meta.json) unclosed.
                with anyio.CancelScope(shield=True):
                    await self.close_all()

    def __len__(self) -> int:
        return len(self._sessions)
