"""Nothing a session made is lost when the server is stopped, and nothing is left running."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import anyio
import pytest
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from faea.contract import ResetResult
from faea.server.session.registry import SessionRegistry
from faea.server.session.session import ServerConfig
from tests.conftest import call_ok, session_dir
from tests.server.video_probe import probe

pytestmark = pytest.mark.anyio


def _processes_mentioning(text: str) -> list[int]:
    found = subprocess.run(["pgrep", "-f", "--", text], capture_output=True, text=True).stdout.split()
    return [int(pid) for pid in found if int(pid) != os.getpid()]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
async def test_signal_mid_recording_saves_video_and_meta(tmp_path: Path, signum: int):
    out = tmp_path / "out"
    params = StdioServerParameters(
        command=sys.executable,
        args=["-m", "faea.cli", "serve", "--benchmark", "fake", "--task", "pick-place", "--out", str(out)],
    )
    async with Client(params) as client:
        await call_ok(client, "reset")
        await call_ok(client, "record", action="start", width=32, height=32)
        await call_ok(client, "step", target=[0.1, 0.1, 0.1], gripper=0, max_steps=10)
        (server,) = _processes_mentioning(f"--out {out}")
        workers = [
            int(p)
            for p in subprocess.run(
                ["pgrep", "-P", str(server), "-f", "faea.server.child"], capture_output=True, text=True
            ).stdout.split()
        ]
        assert len(workers) == 1
        os.kill(server, signum)
        deadline = time.monotonic() + 20
        while _processes_mentioning(f"--out {out}") and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _processes_mentioning(f"--out {out}"), "the server should have exited"
        assert not Path(f"/proc/{workers[0]}").exists(), "the simulator worker should be gone too"
        with pytest.raises(Exception):  # noqa: B017 - the transport is gone; any client error will do
            await client.call_tool("get_obs", {})
    folder = session_dir(out)
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["tool_calls"] == 3 and len(meta["videos"]) == 1
    video = probe(folder / meta["videos"][0])
    assert video["codec"] == "h264"


async def test_idle_sessions_are_closed_and_free_their_slots(tmp_path: Path):
    # 3 s: longer than the resets and the refused call's 1 s wait for a slot, even on a loaded machine.
    registry = SessionRegistry(ServerConfig("fake", "reach", out_root=tmp_path), max_sessions=2, idle_timeout=3.0)
    async with registry.running():
        first, second, third = [await registry.get(key) for key in ("a", "b", "c")]
        await _reset(first)
        await _reset(second)
        assert registry.slots_in_use == 2
        assert "all 2 simulator slot(s)" in str(await _error(_reset(third)))
        assert registry.slots_in_use == 2, "the refused call holds nothing"
        time.sleep(3.1)  # blocking: the background reaper cannot run before the explicit reap below
        assert sorted(await registry.reap()) == ["a", "b", "c"]
        assert len(registry) == 0 and registry.slots_in_use == 0
        assert "idle for more than 3 s" in str(await _error(registry.get("a"))), "its client is told why"
        assert (await _reset(await registry.get("d"))).try_ == 1, "room again once idle ones are gone"


async def test_a_reap_returns_once_its_sessions_are_closed_though_another_reap_runs_beside_it(tmp_path: Path):
    # The background reaper can wake while an explicit reap is still closing its first session: the
    # two must not split the sessions between them, or the first returns with slots still held.
    registry = SessionRegistry(ServerConfig("fake", "reach", out_root=tmp_path), max_sessions=2, idle_timeout=3.0)
    async with registry.running():
        for key in ("a", "b"):
            await _reset(await registry.get(key))
        time.sleep(3.1)  # blocking: neither reap below has started yet
        returned: list[tuple[list[str], int]] = []

        async def reap() -> None:
            ended = await registry.reap()
            returned.append((sorted(ended), registry.slots_in_use))

        async with anyio.create_task_group() as group:
            group.start_soon(reap)
            group.start_soon(reap)
    first = next(r for r in returned if r[0])
    assert first == (["a", "b"], 0), f"one reap ends both and returns with every slot free: {returned}"


async def _reset(session) -> ResetResult:
    """A reset as a tool call makes it: under the session's lock (the reaper spares a busy session)."""
    async with session.lock:
        return await session.reset(None, None)


async def _error(awaitable) -> BaseException:
    try:
        await awaitable
    except BaseException as exc:
        return exc
    raise AssertionError("expected an error")
