"""A real ``faea serve --transport http`` in a subprocess, and MCP clients for it (the HTTP tests and
bench/cancel_soak.py run on these)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Iterator
from contextlib import asynccontextmanager, contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx2
from mcp.client import Client
from mcp.client.streamable_http import streamable_http_client

BANNER_TIMEOUT_S = 60  # a server that has not printed its address by then has failed to start


@dataclass
class Served:
    url: str  # http://127.0.0.1:PORT/mcp
    port: int
    process: subprocess.Popen[bytes]
    log: Path

    @property
    def base(self) -> str:
        return self.url.removesuffix("/mcp")

    def stderr(self) -> str:
        return self.log.read_text(errors="replace")

    def workers(self) -> list[int]:
        """The simulator worker processes this server runs now."""
        found = subprocess.run(
            ["pgrep", "-P", str(self.process.pid), "-f", "faea.server.child"], capture_output=True, text=True
        ).stdout.split()
        return [int(pid) for pid in found]


def faea_command(*args: str) -> list[str]:
    """The command line of ``faea ARGS`` in this interpreter."""
    return [sys.executable, "-m", "faea.cli", *args]


@contextmanager
def serve_http(
    out: Path,
    *args: str,
    benchmark: str = "fake",
    task: str = "pick-place",
    env: dict[str, str] | None = None,
    open_files: int | None = None,
) -> Iterator[Served]:
    """Start the server on a free port (``--port 0``: the banner says which) and stop it afterwards
    (SIGTERM, then SIGKILL after 30 s); `open_files` caps its file descriptors (``ulimit -n``)."""
    out.mkdir(parents=True, exist_ok=True)
    log = out / f"server-{time.monotonic_ns()}.log"
    where = ("--benchmark", benchmark, "--task", task, "--transport", "http", "--port", "0", "--out", str(out))
    with open(log, "wb") as sink:
        process = subprocess.Popen(
            faea_command("serve", *where, *args),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=sink,
            env={**os.environ, **(env or {})},
            preexec_fn=None if open_files is None else lambda: _limit_files(open_files),
        )
    try:
        deadline = time.monotonic() + BANNER_TIMEOUT_S
        while not (match := re.search(r"on (http://\S+:(\d+)/mcp)", log.read_text(errors="replace"))):
            if process.poll() is not None:
                raise RuntimeError(f"the server exited: {log.read_text()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"no banner within {BANNER_TIMEOUT_S} s: {log.read_text()}")
            time.sleep(0.05)
        url = match.group(1).replace("0.0.0.0", "127.0.0.1")
        yield Served(url, int(match.group(2)), process, log)
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _limit_files(count: int) -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_NOFILE, (count, count))


def view_url(served: Served, timeout: float = 30.0) -> str:
    """The address of the server's live view, from the login link its banner printed."""
    deadline = time.monotonic() + timeout
    while not (match := re.search(r"view: (http://[^/\s]+/)", served.stderr())):
        if time.monotonic() > deadline:
            raise TimeoutError(f"no view: line within {timeout:g} s: {served.stderr()}")
        time.sleep(0.05)
    return match.group(1)


def bearer(token: str | None) -> dict[str, str]:
    return {"authorization": f"Bearer {token}"} if token else {}


@asynccontextmanager
async def connect(
    url: str,
    *,
    token: str | None = None,
    headers: dict[str, str] | None = None,
    mode: str = "legacy",
    terminate_on_close: bool = True,
    seen: dict[str, str] | None = None,
    max_event_bytes: int = 1 << 20,
) -> AsyncIterator[Client]:
    """An MCP client on `url`: the handshake protocol by default (``mode="legacy"``), or the stateless one.

    `seen` collects the ``mcp-session-id`` the server gave (to play an attacker who learnt it).
    """

    async def remember(response: httpx2.Response) -> None:
        if seen is not None and "mcp-session-id" in response.headers:
            seen["id"] = response.headers["mcp-session-id"]

    hooks = {"response": [remember]}
    async with httpx2.AsyncClient(headers={**bearer(token), **(headers or {})}, event_hooks=hooks, timeout=60) as http:
        transport = streamable_http_client(
            url, http_client=http, terminate_on_close=terminate_on_close, max_sse_event_size=max_event_bytes
        )
        async with Client(transport, mode=mode) as client:  # type: ignore[arg-type]
            yield client
