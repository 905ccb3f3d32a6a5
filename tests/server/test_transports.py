"""The server over real transports: stdio with the official client, and streamable HTTP sessions."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from pathlib import Path

import anyio
import pytest
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from tests.server.http_server import MODERN, call, connect, new_token_session, ok, serve_http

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


async def test_each_stdio_process_logs_its_own_session_id(tmp_path: Path):
    for run in ("first", "second"):
        command = ["-m", "faea.cli", "serve", "--benchmark", "fake", "--task", "reach", "--out", str(tmp_path / run)]
        async with Client(StdioServerParameters(command=sys.executable, args=command)) as client:
            assert not (await client.call_tool("reset", {})).is_error
    logged = [json.loads((folder / "tool_calls.jsonl").read_text()) for folder in tmp_path.glob("*/*")]
    assert len(logged) == 2 and logged[0]["session"] != logged[1]["session"], "two processes, two sessions"


@pytest.fixture
def http_server(tmp_path: Path) -> Iterator[str]:
    with serve_http(tmp_path, "--max-sessions", "2") as served:
        yield served.url


async def _session(url: str, seed: int, moves: int) -> tuple[dict, dict]:
    async with connect(url) as client:  # the handshake protocol carries session ids
        opening = await ok(client, "reset", seed=seed)
        for _ in range(moves):
            await ok(client, "step", target=[0.1, 0.1, 0.3], gripper=0)
        obs = await ok(client, "get_obs")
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
    async with connect(http_server, mode=MODERN) as client:  # the stateless protocol: no session id
        failed, text = await call(client, "reset")
    assert failed and "POST /mcp/sessions" in text and "x-faea-session" in text


async def test_a_server_issued_session_token_names_a_stateless_session(http_server: str):
    token = await new_token_session(http_server.removesuffix("/mcp"))
    headers = {"x-faea-session": token}
    async with connect(http_server, mode=MODERN, headers=headers) as client:
        first = await ok(client, "reset")
    async with connect(http_server, mode=MODERN, headers=headers) as client:
        second = await ok(client, "reset")
    assert (first["try"], second["try"]) == (1, 2), "the same issued session keeps its tries"
    async with connect(http_server, mode=MODERN, headers={"x-faea-session": "alpha"}) as client:
        failed, text = await call(client, "reset")
    assert failed and "not a live session of this server" in text, "a name the client picks is not a session"


def test_http_binds_to_loopback_by_default():
    from faea.cli.main import build_parser

    args = build_parser().parse_args(["serve", "--benchmark", "fake", "--task", "reach", "--transport", "http"])
    assert args.host == "127.0.0.1"
