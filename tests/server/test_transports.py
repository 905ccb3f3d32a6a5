"""The server over real transports: stdio with the official client, and streamable HTTP sessions."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import anyio
import httpx2
import pytest
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from tests.conftest import faea_command

pytestmark = pytest.mark.anyio


async def test_stdio_subprocess_with_the_official_client(tmp_path: Path):
    params = StdioServerParameters(
        command=sys.executable,
        args=[
            "-m",
            "faea.cli",
            "serve",
            "--benchmark",
            "metaworld",
            "--task",
            "reach-v3",
            "--out",
            str(tmp_path),
        ],
    )
    async with Client(params) as client:
        opening = json.loads((await client.call_tool("reset", {})).content[0].text)
        goal = opening["state"]["goal_pos"]
        step = await client.call_tool("step", {"target": goal, "gripper": -1, "max_steps": 200, "tolerance": 0.005})
        result = json.loads(step.content[0].text)
        verdict = json.loads((await client.call_tool("check_success", {})).content[0].text)
    assert opening["action"]["control_hz"] == 80.0 and opening["instruction"].startswith("reach")
    assert result["success"] and verdict["success"]
    # The arm cannot get lower there: the segment ends early as stalled instead of spending 200 steps.
    assert not result["reached"] and result["distance"] > 0.01 and result["stalled"] and result["steps"] < 200
    (folder,) = tmp_path.iterdir()
    assert json.loads((folder / "meta.json").read_text())["success"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def http_server(tmp_path: Path):
    port = _free_port()
    process = subprocess.Popen(
        faea_command(
            "serve",
            "--benchmark",
            "fake",
            "--task",
            "pick-place",
            "--transport",
            "http",
            "--port",
            str(port),
            "--out",
            str(tmp_path),
            "--max-sessions",
            "2",
        ),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    url = f"http://127.0.0.1:{port}/mcp"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        assert process.poll() is None, process.stderr.read().decode()
        time.sleep(0.1)
    yield url
    process.terminate()
    process.wait(timeout=30)


async def _session(url: str, seed: int, moves: int) -> tuple[dict, dict]:
    async with Client(url, mode="legacy") as client:  # the handshake protocol carries session ids
        opening = json.loads((await client.call_tool("reset", {"seed": seed})).content[0].text)
        for _ in range(moves):
            await client.call_tool("step", {"target": [0.1, 0.1, 0.3], "gripper": 0})
        obs = json.loads((await client.call_tool("get_obs", {})).content[0].text)
        return opening, obs


async def test_two_concurrent_http_sessions_are_isolated(http_server: str, tmp_path: Path):
    results: dict[int, tuple[dict, dict]] = {}

    async def run(seed: int, moves: int) -> None:
        results[seed] = await _session(http_server, seed, moves)

    async with anyio.create_task_group() as group:
        group.start_soon(run, 1, 3)
        group.start_soon(run, 2, 7)
    (open1, obs1), (open2, obs2) = results[1], results[2]
    assert open1["try"] == open2["try"] == 1, "each session counts its own tries"
    assert obs1["t"] == 3 and obs2["t"] == 7, "each session steps its own simulator"
    assert open1["state"]["cube_pos"] != open2["state"]["cube_pos"]
    assert len([p for p in tmp_path.iterdir() if p.is_dir()]) == 2, "one output folder per session"


async def test_http_request_without_a_session_is_told_how_to_connect(http_server: str):
    async with Client(http_server) as client:  # the stateless protocol: no session id
        result = await client.call_tool("reset", {})
    assert result.is_error and "x-faea-session" in result.content[0].text


async def test_http_session_header_names_a_session(http_server: str):
    headers = {"x-faea-session": "alpha"}
    async with httpx2.AsyncClient(headers=headers) as http:
        from mcp.client.streamable_http import streamable_http_client

        async with Client(streamable_http_client(http_server, http_client=http)) as client:
            first = json.loads((await client.call_tool("reset", {})).content[0].text)
        async with Client(streamable_http_client(http_server, http_client=http)) as client:
            second = json.loads((await client.call_tool("reset", {})).content[0].text)
    assert (first["try"], second["try"]) == (1, 2), "the same named session keeps its tries"


def test_http_binds_to_loopback_by_default():
    from faea.cli.main import build_parser

    args = build_parser().parse_args(["serve", "--benchmark", "fake", "--task", "reach", "--transport", "http"])
    assert args.host == "127.0.0.1"
