"""Shared fixtures: in-process MCP clients over the real server, and tool-call helpers."""

from __future__ import annotations

import json
import os
import signal
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import pytest
from mcp.client import Client

from faea.launcher.offline.served import faea_command as faea_command  # re-exported: the tests run the CLI with it
from faea.server.mcp.server import build_server
from faea.server.session.session import ServerConfig

# A suite started in the background by a non-interactive shell (`make test &`) inherits SIGINT ignored,
# and so would every faea it starts: the Ctrl-C tests would send a signal no one hears. A handler,
# unlike SIG_IGN, is not inherited across exec, so with one set here every child starts with the default.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def anyio_backend() -> str:
    return "asyncio"


@asynccontextmanager
async def connect(out: Path, benchmark: str = "fake", task: str = "pick-place", **config: Any) -> AsyncIterator[Client]:
    """The real MCP server, in process, behind the official client."""
    app = build_server(ServerConfig(benchmark=benchmark, task=task, out_root=out, **config))
    async with Client(app) as client:
        yield client


@pytest.fixture
def client_factory(tmp_path: Path) -> Callable[..., Any]:
    return lambda **kwargs: connect(tmp_path, **kwargs)


async def call_ok(client: Client, tool: str, **arguments: Any) -> dict[str, Any]:
    result = await client.call_tool(tool, arguments)
    assert not result.is_error, result.content[0].text
    return json.loads(result.content[0].text)


async def call_error(client: Client, tool: str, **arguments: Any) -> str:
    result = await client.call_tool(tool, arguments)
    assert result.is_error, f"{tool}({arguments}) should have failed: {result.content[0].text}"
    return result.content[0].text


def session_dir(root: Path) -> Path:
    (found,) = [p for p in root.iterdir() if p.is_dir()]
    return found


def skip_unless_installed(reason: str) -> None:
    """Skip on a developer's machine that lacks an optional simulator; in CI, where `make install`
    provides every simulator, the same condition is a failure, never a silent skip."""
    if os.environ.get("CI"):
        pytest.fail(f"CI must have this installed: {reason}")
    pytest.skip(reason, allow_module_level=True)


def import_or_skip(module: str, reason: str) -> None:
    try:
        __import__(module)
    except ImportError:
        skip_unless_installed(reason)


def require_maniskill() -> None:
    """Skip (or, in CI, fail) where ManiSkill or its Vulkan device (Mesa's lavapipe without a GPU) is missing."""
    import_or_skip("mani_skill", "ManiSkill (faea[maniskill]) is not installed")
    from faea.adapters.maniskill import vulkan_device_summary
    from faea.adapters.registry import BenchmarkUnavailableError

    try:
        vulkan_device_summary()
    except BenchmarkUnavailableError as exc:
        skip_unless_installed(str(exc))
