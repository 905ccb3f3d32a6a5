"""Helpers for the live view's tests: a served session with its view, HTTP requests and an event stream
read the way a browser would (in a thread, so the server's event loop keeps serving).

Requests carry the operator's credential (the view key the server published for this user) unless a
test says otherwise (`credential=False`, or its own ``authorization`` header)."""

from __future__ import annotations

import json
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import anyio
from mcp.client import Client

from faea.launcher.offline.events import EventStream as SessionEvents
from faea.server.live.access import login_link, published_key
from faea.server.mcp.server import build_server
from faea.server.session.registry import SessionRegistry
from faea.server.session.session import ServerConfig


@asynccontextmanager
async def viewed(
    out: Path, benchmark: str = "fake", task: str = "pick-place", idle_timeout: float | None = None, **config: Any
) -> AsyncIterator[Any]:
    """The real MCP server with its live view, behind the official client: yields (client, view URL, registry)."""
    server_config = ServerConfig(benchmark=benchmark, task=task, out_root=out, view_port=0, **config)
    registry = SessionRegistry(server_config, max_sessions=1, idle_timeout=idle_timeout)
    async with Client(build_server(server_config, registry=registry)) as client:
        assert registry.live is not None and registry.live.url is not None
        yield client, registry.live.url, registry


def base_of(url: str) -> str:
    """A view's address (``http://127.0.0.1:PORT/``) from any of its URLs, its printed login link included."""
    parts = urllib.parse.urlsplit(url)
    return f"{parts.scheme}://{parts.netloc}/"


def operator(url: str) -> dict[str, str]:
    """The operator's bearer credential for the view at `url` (the key its server published)."""
    key = published_key(url)
    assert key is not None, f"no view key published for {url}"
    return {"authorization": f"Bearer {key}"}


def browser_link(url: str) -> str:
    """A one-time login link for the view at `url`, as `faea view-link` makes it."""
    key = published_key(url)
    assert key is not None, f"no view key published for {url}"
    return login_link(base_of(url), key)


def request(
    url: str, body: Any = None, headers: dict[str, str] | None = None, credential: bool = True
) -> tuple[int, Any]:
    """GET (or POST `body` as JSON); the status and the decoded answer (bytes when it is not JSON)."""
    data = None if body is None else json.dumps(body).encode()
    sent = {"content-type": "application/json"} if body is not None else {}
    if credential and "authorization" not in {k.lower() for k in headers or {}}:
        sent.update(operator(url))
    sent.update(headers or {})
    prepared = urllib.request.Request(url, data=data, headers=sent, method="GET" if body is None else "POST")
    try:
        with urllib.request.urlopen(prepared, timeout=20) as response:
            status, raw = response.status, response.read()
    except urllib.error.HTTPError as exc:
        status, raw = exc.code, exc.read()
    try:
        return status, json.loads(raw)
    except ValueError:
        return status, raw


async def fetch(
    url: str, body: Any = None, headers: dict[str, str] | None = None, credential: bool = True
) -> tuple[int, Any]:
    return await anyio.to_thread.run_sync(lambda: request(url, body, headers, credential))


class EventStream(SessionEvents):
    """A session's events with the operator's credential unless `headers` say otherwise."""

    def __init__(self, url: str, headers: dict[str, str] | None = None) -> None:
        super().__init__(url, operator(url) if headers is None else headers)


async def watch(url: str) -> EventStream:
    stream = await anyio.to_thread.run_sync(lambda: EventStream(url + "api/sessions/current/events"))
    await stream.next("snapshot")
    return stream


async def held_until_resumed(client: Client, tool: str, resume: Any, while_held: Any = None) -> None:
    """Call `tool` on a paused session: it must still wait after a second (`while_held()` checks more
    then), and finish within 10 s of `resume()`."""
    done = anyio.Event()

    async def call() -> None:
        result = await client.call_tool(tool, {})
        assert not result.is_error, result.content[0].text
        done.set()

    async with anyio.create_task_group() as tasks:
        tasks.start_soon(call)
        await anyio.sleep(1.0)
        assert not done.is_set(), "a paused session's next call waits"
        if while_held is not None:
            await while_held()
        await resume()
        with anyio.fail_after(10):
            await done.wait()
