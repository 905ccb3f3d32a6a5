"""A live-view session's server-sent events, read the way an open page reads them: in a thread, into a
queue, so that the server's event loop (in the same process or not) keeps serving."""

from __future__ import annotations

import contextlib
import http.client
import json
import queue
import socket
import threading
import urllib.parse
from typing import Any

import anyio


class EventStream:
    """``GET url`` with `headers` (the view's credential), its ``data:`` lines parsed into `events`."""

    def __init__(self, url: str, headers: dict[str, str]) -> None:
        self.events: queue.Queue[dict[str, Any]] = queue.Queue()
        parts = urllib.parse.urlsplit(url)
        self._connection = http.client.HTTPConnection(parts.hostname, parts.port, timeout=60)
        self._connection.request("GET", parts.path, headers=headers)
        self._response = self._connection.getresponse()
        if self._response.status != 200:
            raise ConnectionError(f"GET {url}: {self._response.status} {self._response.read()!r}")
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        try:
            for line in self._response:
                if line.startswith(b"data:"):
                    self.events.put(json.loads(line[5:]))
        except (OSError, ValueError, AttributeError):  # the page left (`close`)
            return

    async def next(self, kind: str, timeout: float = 30.0) -> dict[str, Any]:
        """The next event of `kind` (others are skipped)."""
        with anyio.fail_after(timeout):
            while True:
                try:
                    event = self.events.get_nowait()
                except queue.Empty:
                    await anyio.sleep(0.02)
                    continue
                if event["type"] == kind:
                    return event

    def close(self) -> None:
        """Leave the page: the connection goes at once (a blocked read is woken, not waited for)."""
        with contextlib.suppress(OSError):
            self._connection.sock.shutdown(socket.SHUT_RDWR)
        self._connection.close()
