"""A call the client cancels (Esc in a host, a timeout in a script) never desynchronizes the session.

Over real MCP clients on real transports (stdio and streamable HTTP), on the fake simulator, robosuite
and LIBERO: a `step` cancelled mid-segment stops at its next control step, what it ran counts in `t`
and the episode, and every later call gets its own reply.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import anyio
import pytest
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from tests.conftest import faea_command, import_or_skip
from tests.server.http_server import connect as connect_http
from tests.server.http_server import ok, serve_http, solve_fake

pytestmark = pytest.mark.anyio


@asynccontextmanager
async def stdio(out: Path, benchmark: str, task: str, *args: str) -> AsyncIterator[Client]:
    command = ["-m", "faea.cli", "serve", "--benchmark", benchmark, "--task", task, "--out", str(out), *args]
    async with Client(StdioServerParameters(command=sys.executable, args=command)) as client:
        yield client


async def cancel_step_then_use_every_tool(client: Client, after_s: float, **step: Any) -> dict[str, Any]:
    """Reset, cancel `step` after `after_s` seconds, then each tool once; checks each answers for itself."""
    opening = await ok(client, "reset")
    with anyio.move_on_after(after_s) as waited:
        await client.call_tool("step", step)
    assert waited.cancelled_caught, "the step finished before it could be cancelled: make it longer"
    planned = step["max_steps"] * (1 + len(step.get("waypoints", [])))
    obs = await ok(client, "get_obs")
    (cancelled,) = obs["cancelled_calls"]
    assert cancelled["tool"] == "step" and cancelled["stopped_by"] == "cancel"
    assert cancelled["completed"] is False, "a step the cancel stopped early did not run to its end"
    assert 0 < cancelled["steps_run"] < planned, "the simulator stopped partway through the step"
    assert obs["t"] == cancelled["t"] == cancelled["steps_run"], "t counts exactly the steps that ran"
    assert "instruction" not in obs and "segments" not in obs, "get_obs got its own reply"
    verdict = await ok(client, "check_success")
    assert set(verdict) == {"success", "try", "t", "succeeded_at_step"} and verdict["t"] == obs["t"]
    moved = await ok(client, "step", target=obs["hand_pos"], gripper=-1, max_steps=3)
    assert moved["steps"] == 3 and moved["t"] == obs["t"] + 3 and "cancelled_calls" not in moved
    again = await ok(client, "reset")
    assert again["try"] == opening["try"] + 1 and again["instruction"] == opening["instruction"]
    return {"opening": opening, "obs": obs, "steps_run": cancelled["steps_run"]}


def logged_calls(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / "tool_calls.jsonl").read_text().splitlines()]


def replay(folder: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(faea_command("replay", str(folder)), capture_output=True, text=True, timeout=300)


async def test_fake_over_stdio_a_cancelled_step_counts_and_its_success_replays(tmp_path: Path):
    async with stdio(tmp_path, "fake", "slow") as client:  # every control step takes 20 ms
        seen = await cancel_step_then_use_every_tool(client, 1.0, target=[0.25, 0.25, 0.3], gripper=-1, max_steps=300)
        opening = await ok(client, "reset")
        first, *rest = solve_fake(opening["state"])
        with anyio.move_on_after(0.1):  # cut the approach to the cube short: the rest of the try goes on from there
            await client.call_tool("step", first)
        for move in [first, *rest]:
            result = await ok(client, "step", **move)
        verdict = await ok(client, "check_success")
    assert result["success"] and verdict["success"] and verdict["try"] == 3
    (folder,) = tmp_path.iterdir()
    calls = logged_calls(folder)
    assert [c.get("cancelled", False) for c in calls if c["tool"] == "step"] == [True, False, True, False, False, False]
    assert json.loads(calls[1]["result"])["steps"] == seen["steps_run"], "the log holds what the cancelled step ran"
    episode = json.loads((folder / "episode.json").read_text())
    assert len(episode["actions"]) == 4, "the cut-short approach is in the episode, with the steps it ran"
    done = replay(folder)
    assert done.returncode == 0, done.stdout + done.stderr
    assert json.loads(done.stdout)["matches_claim"]


async def test_fake_over_http_a_cancelled_step_counts_and_its_success_replays(tmp_path: Path):
    with serve_http(tmp_path, task="slow") as served:
        async with connect_http(served.url) as client:
            await cancel_step_then_use_every_tool(client, 1.0, target=[0.25, 0.25, 0.3], gripper=-1, max_steps=300)
            opening = await ok(client, "reset")
            first, *rest = solve_fake(opening["state"])
            with anyio.move_on_after(0.1):
                await client.call_tool("step", first)
            for move in [first, *rest]:
                await ok(client, "step", **move)
            assert (await ok(client, "check_success"))["success"]
    (folder,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    done = replay(folder)
    assert done.returncode == 0, done.stdout + done.stderr


async def test_a_step_past_the_step_timeout_returns_what_it_ran(tmp_path: Path):
    async with stdio(tmp_path, "fake", "slow", "--step-timeout", "1") as client:
        await ok(client, "reset")
        result = await ok(client, "step", target=[0.25, 0.25, 0.3], gripper=-1, max_steps=300)
        obs = await ok(client, "get_obs")
    assert result["stopped_by"] == "timeout" and 0 < result["steps"] < 300
    assert any("step timeout" in note for note in result["notes"])
    assert obs["t"] == result["t"] == result["steps"], "the stopped step's steps count"


async def test_robosuite_over_http_a_cancelled_step_leaves_every_reply_in_step(tmp_path: Path):
    import_or_skip("robosuite", "robosuite (faea[libero]) is not installed")
    with serve_http(tmp_path, "--step-timeout", "300", benchmark="robosuite", task="Lift") as served:
        async with connect_http(served.url) as client:
            hand = (await ok(client, "reset"))["state"]["hand_pos"]
            hold = {"target": hand, "gripper": -1, "max_steps": 500}  # held in place: each segment runs all 500 steps
            await cancel_step_then_use_every_tool(client, 2.0, **hold, waypoints=[hold, hold])


async def test_libero_over_stdio_a_cancelled_step_leaves_every_reply_in_step(tmp_path: Path):
    import_or_skip("libero", "LIBERO (faea[libero]) is not installed")
    async with stdio(tmp_path, "libero", "libero_object/0") as client:
        hand = (await ok(client, "reset"))["state"]["hand_pos"]
        seen = await cancel_step_then_use_every_tool(client, 1.5, target=hand, gripper=-1, max_steps=250)
    assert seen["obs"]["t"] == seen["steps_run"]


@pytest.mark.parametrize("leaving", ["stdin closed", "SIGINT"])
def test_a_client_that_leaves_mid_step_leaves_the_step_logged_with_what_it_ran(tmp_path: Path, leaving: str):
    """A raw stdio client that goes away while a step runs, without a cancel notification: it closes its
    end of the pipe (the MCP SDK's clients), or sends SIGINT (Claude Code's shutdown)."""
    server = subprocess.Popen(
        faea_command("serve", "--benchmark", "fake", "--task", "slow", "--out", str(tmp_path)),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    assert server.stdin is not None and server.stdout is not None

    def send(message: dict[str, Any]) -> None:
        server.stdin.write((json.dumps({"jsonrpc": "2.0", **message}) + "\n").encode())
        server.stdin.flush()

    def answer(request_id: int) -> dict[str, Any]:
        while True:
            message = json.loads(server.stdout.readline())
            if message.get("id") == request_id:
                return message

    hello = {"protocolVersion": "2025-11-25", "capabilities": {}, "clientInfo": {"name": "leaver", "version": "0"}}
    send({"id": 1, "method": "initialize", "params": hello})
    answer(1)
    send({"method": "notifications/initialized"})
    send({"id": 2, "method": "tools/call", "params": {"name": "reset", "arguments": {}}})
    answer(2)
    step = {"target": [0.25, 0.25, 0.3], "gripper": -1, "max_steps": 300}  # 6 s of control steps
    send({"id": 3, "method": "tools/call", "params": {"name": "step", "arguments": step}})
    time.sleep(1.5)
    if leaving == "SIGINT":
        server.send_signal(signal.SIGINT)
    server.stdin.close()
    code = server.wait(timeout=30)
    assert code == (130 if leaving == "SIGINT" else 0), "the server saves its files and exits on its own"
    (folder,) = tmp_path.iterdir()
    _reset, logged = logged_calls(folder)
    assert logged["tool"] == "step" and logged["cancelled"] is True
    assert 0 < json.loads(logged["result"])["steps"] < 300, "the step stopped when its client left, and is logged"
    assert json.loads((folder / "meta.json").read_text())["tool_calls"] == 2


async def test_a_cancelled_skill_stops_at_its_next_control_step_and_counts(tmp_path: Path):
    async with stdio(tmp_path, "fake", "slow", "--tools", "skills") as client:  # 20 ms per control step
        await ok(client, "reset")
        with anyio.move_on_after(0.5) as waited:  # a pick here runs 44 control steps at least: 0.88 s
            await client.call_tool("pick", {"object": "cube"})
        assert waited.cancelled_caught, "the skill finished before it could be cancelled"
        obs = await ok(client, "get_obs")
        (cancelled,) = obs["cancelled_calls"]
        assert cancelled["tool"] == "pick" and cancelled["completed"]
        assert obs["t"] == cancelled["t"] == cancelled["steps_run"] > 0, "t counts exactly the steps that ran"
        again = await ok(client, "pick", object="cube")
        assert again["t"] == obs["t"] + again["steps"] and "cancelled_calls" not in again
    (folder,) = tmp_path.iterdir()
    assert [c["tool"] for c in logged_calls(folder)] == ["reset", "pick", "get_obs", "pick"]
    assert logged_calls(folder)[1]["cancelled"] is True
