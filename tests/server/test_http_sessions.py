"""Simulator slots that free themselves, and workers that cannot stall anyone else (real HTTP, loopback)."""

from __future__ import annotations

import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import anyio
import httpx2
import pytest

from tests.server.http_server import MODERN, call, connect, new_token_session, ok, serve_http

pytestmark = pytest.mark.anyio

INSPECTOR = "@modelcontextprotocol/inspector@0.15.0"  # the newest that runs on Node 20


async def _eventually(condition, what: str, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, what
        await anyio.sleep(0.05)


async def test_a_slot_is_freed_on_delete_and_on_client_close(tmp_path: Path):
    with serve_http(tmp_path, "--max-sessions", "1") as served:
        for _ in range(2):  # the SDK client's close sends DELETE
            async with connect(served.url) as client:
                await ok(client, "reset")
        for _ in range(2):  # a client that just goes away (its event stream closes, no DELETE)
            async with connect(served.url, terminate_on_close=False) as client:
                await ok(client, "reset")
        token = await new_token_session(served.base)
        async with connect(served.url, mode=MODERN, headers={"x-faea-session": token}) as client:
            await ok(client, "reset")
            async with httpx2.AsyncClient() as http:
                ended = await http.delete(f"{served.base}/mcp/sessions", headers={"x-faea-session": token})
            assert ended.status_code == 204
            failed, text = await call(client, "get_obs")
            assert failed and "not a live session" in text
        async with connect(served.url) as client:
            assert (await ok(client, "reset"))["try"] == 1, "the stateless session's DELETE freed its slot"
        await _eventually(lambda: not served.workers(), "the last session's DELETE stopped its simulator")
    metas = [json.loads(p.read_text()) for p in tmp_path.glob("*/meta.json")]
    assert len(metas) == 6 and all(m["num_tries"] == 1 for m in metas), "each session saved its files"


async def test_a_full_server_says_what_to_do_and_a_failed_call_holds_nothing(tmp_path: Path):
    with serve_http(tmp_path, "--max-sessions", "1", "--allow-task-switch", "--idle-timeout", "120") as served:
        async with connect(served.url) as failing:
            for tool in ("get_obs", "check_success", "step"):
                arguments = {"target": [0, 0, 0.1], "gripper": 0} if tool == "step" else {}
                assert (await call(failing, tool, **arguments))[0], "no try yet: refused"
            failed, text = await call(failing, "reset", task="fail-start")
            assert failed and "cannot build its scene" in text
            async with connect(served.url) as holder:
                await ok(holder, "reset")  # the failed calls held nothing: the one slot is free
                failed, text = await call(failing, "reset")
                assert failed and "all 1 simulator slot(s) of this server are in use" in text
                assert "DELETE" in text and "call reset again in about" in text and "--idle-timeout 120" in text
            assert (await ok(failing, "reset"))["try"] == 1, "the holder's DELETE freed the slot"


async def test_twenty_one_shot_clients_with_two_slots(tmp_path: Path):
    """Like the MCP Inspector's CLI: connect, call, exit without DELETE, twenty times in a row."""
    with serve_http(tmp_path, "--max-sessions", "2") as served:
        for i in range(20):
            async with connect(served.url, terminate_on_close=False) as client:
                opening = await ok(client, "reset", seed=i)
                assert opening["try"] == 1
        assert len(served.workers()) <= 2


@pytest.mark.timeout(600)
def test_twenty_mcp_inspector_cli_calls_with_two_slots(tmp_path: Path):
    """The real MCP Inspector CLI (installed into a cache folder on first use; needs Node's npm)."""
    npm = shutil.which("npm")
    if npm is None:
        pytest.skip("npm is not installed; test_twenty_one_shot_clients_with_two_slots emulates the Inspector")
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "faea" / "inspector-0.15.0"
    cli = cache / "node_modules" / "@modelcontextprotocol" / "inspector" / "cli" / "build" / "cli.js"
    if not cli.exists():
        install = [npm, "install", "--no-audit", "--no-fund", "--prefix", str(cache), INSPECTOR]
        subprocess.run(install, check=True, capture_output=True, timeout=300)
    with serve_http(tmp_path, "--max-sessions", "2") as served:
        for i in range(20):
            command = ["node", str(cli), "--cli", served.url, "--transport", "http", "--method", "tools/call"]
            done = subprocess.run(
                [*command, "--tool-name", "reset", "--tool-arg", f"seed={i}"],
                capture_output=True,
                text=True,
                timeout=120,
            )
            assert done.returncode == 0, done.stdout + done.stderr
            result = json.loads(done.stdout)
            assert not result.get("isError"), f"call {i + 1}: {result}"
            assert json.loads(result["content"][0]["text"])["try"] == 1


# Run in its own process, so that the test's event loop (and its GIL) cannot slow the polling down.
# The worker sends its 8 MB reply in one blocking send(), which waits inside the kernel while the
# server drains the socket: stop it as soon as it is seen inside that send (mid-reply).
_SENDING = {"x86_64": {"44", "46"}, "aarch64": {"206", "211"}}  # sendto, sendmsg
_STOPPER = """
import os, signal, sys, time
worker, sending = int(sys.argv[1]), set(sys.argv[2].split(","))
deadline = time.monotonic() + 10
while time.monotonic() < deadline:
    with open(f"/proc/{worker}/syscall") as f:
        if f.read().split(" ", 1)[0] in sending:
            os.kill(worker, signal.SIGSTOP)
            print("stopped", flush=True)
            break
"""


async def test_a_worker_stopped_mid_reply_delays_no_other_session(tmp_path: Path):
    with serve_http(tmp_path, "--step-timeout", "3", task="flood") as served:
        async with connect(served.url, max_event_bytes=64 << 20) as stalled, connect(served.url) as other:
            await ok(stalled, "reset")
            (worker,) = served.workers()
            await ok(other, "reset")
            outcome: dict[str, tuple[bool, str]] = {}
            caught, latencies = False, []
            for _ in range(20):  # until the stop lands inside a reply (the first try nearly always does)
                finished = threading.Event()

                async def big_step(done: threading.Event = finished) -> None:
                    outcome["step"] = await call(stalled, "step", target=[0.1, 0.1, 0.3], gripper=0)
                    done.set()

                sending = ",".join(_SENDING[platform.machine()])
                stopper = subprocess.Popen(
                    [sys.executable, "-c", _STOPPER, str(worker), sending], stdout=subprocess.PIPE, text=True
                )
                await anyio.sleep(0.3)  # the stopper is polling
                async with anyio.create_task_group() as group:
                    group.start_soon(big_step)
                    while stopper.poll() is None and not finished.is_set():
                        await anyio.sleep(0.01)
                    stopper.kill()
                    stopped = stopper.communicate()[0].strip() == "stopped"
                    await anyio.sleep(0.2)
                    caught = stopped and not finished.is_set()
                    if stopped and not caught:
                        os.kill(worker, signal.SIGCONT)  # stopped too late: let it finish, try again
                    while caught and not finished.is_set():  # the stalled session waits; the other must not
                        started = time.perf_counter()
                        await ok(other, "check_success")  # small replies: the other session has not moved
                        latencies.append(time.perf_counter() - started)
                        await anyio.sleep(0.05)
                if caught:
                    break
            assert caught, "the worker was never caught mid-reply"
            assert len(latencies) >= 10 and max(latencies) < 1.0, latencies
            failed, text = outcome["step"]
            assert failed and "did not answer within 3 s" in text, "the step timeout covers the whole reply"
            assert not Path(f"/proc/{worker}").exists(), "the stopped worker was killed"
            assert (await ok(stalled, "reset"))["try"] == 2, "a reset starts a fresh simulator"


async def test_the_idle_reaper_leaves_a_busy_session_alone(tmp_path: Path):
    # --idle-timeout 2 (the reaper looks every 0.5 s); the "hang" task's third control step never
    # returns, so that step call keeps its session busy for the whole --step-timeout of 5 s.
    with serve_http(tmp_path, "--idle-timeout", "2", "--step-timeout", "5", task="hang") as served:
        async with connect(served.url) as busy, connect(served.url) as idle:
            await ok(busy, "reset")
            (busy_worker,) = served.workers()
            await ok(idle, "reset")
            await ok(busy, "step", target=[0, 0, 0.1], gripper=0, max_steps=2)
            seen: list[list[int]] = []
            async with anyio.create_task_group() as group:

                async def watch() -> None:
                    while True:
                        seen.append(served.workers())
                        await anyio.sleep(0.25)

                group.start_soon(watch)
                started = time.monotonic()
                failed, text = await call(busy, "step", target=[0, 0, 0.1], gripper=0)
                group.cancel_scope.cancel()
            assert time.monotonic() - started > 4.5 and failed and "did not answer within 5 s" in text, text
            # While the busy call ran, the reaper ended the idle session and only that one.
            assert [busy_worker] in seen, f"the idle session was never reaped: {seen}"
            assert all(busy_worker in workers for workers in seen), "the busy session's simulator was stopped"
            # Idle time counts from the end of the last call, not its start: the session lives on.
            await anyio.sleep(0.5)
            assert (await ok(busy, "reset"))["try"] == 2
            with pytest.raises(Exception, match="Session not found"):  # its MCP session was ended (404)
                await idle.call_tool("get_obs", {})
    metas = {json.loads(p.read_text())["num_tries"] for p in tmp_path.glob("*/meta.json")}
    assert metas == {1, 2}, "both sessions saved their files"
