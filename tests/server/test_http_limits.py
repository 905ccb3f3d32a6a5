"""Fair shares, bounded requests and honest refusals on the HTTP transport (a real `faea serve` on loopback)."""

from __future__ import annotations

import json
import secrets
import socket
import time
from pathlib import Path

import httpx2
import pytest

from faea.server.http.limits import CLIENT_SHARE
from faea.server.session.tokens import MAX_TOKENS
from tests.server.http_server import MODERN, bearer, connect, ok, serve_http

pytestmark = pytest.mark.anyio

GREEDY = "greedy-" + secrets.token_urlsafe(24)
POLITE = "polite-" + secrets.token_urlsafe(24)
INITIALIZE = {
    "jsonrpc": "2.0",
    "id": 1,
    "method": "initialize",
    "params": {"protocolVersion": "2025-11-25", "capabilities": {}, "clientInfo": {"name": "probe", "version": "0"}},
}
JSON_HEADERS = {"content-type": "application/json", "accept": "application/json, text/event-stream"}


def _tool_call(name: str, request_id: int = 2) -> dict:
    return {"jsonrpc": "2.0", "id": request_id, "method": "tools/call", "params": {"name": name, "arguments": {}}}


@pytest.fixture
def token_file(tmp_path: Path) -> str:
    path = tmp_path / "tokens"
    path.write_text(f"{GREEDY}\n{POLITE}\n")
    path.chmod(0o600)
    return str(path)


async def test_a_client_that_takes_its_share_of_both_pools_leaves_the_others_served(tmp_path: Path, token_file: str):
    with serve_http(tmp_path / "out", "--auth-token-file", token_file) as served:
        with httpx2.Client(headers=bearer(GREEDY), timeout=30) as greedy:
            issued = 0
            while (taken := greedy.post(f"{served.base}/mcp/sessions")).status_code == 201:
                issued += 1
            assert issued == int(MAX_TOKENS * CLIENT_SHARE) and taken.status_code == 429
            assert "its share" in taken.json()["error"] and "session tokens" in taken.json()["error"]
            opened = 0
            while (handshake := greedy.post(served.url, json=INITIALIZE, headers=JSON_HEADERS)).status_code == 200:
                opened += 1
            assert handshake.status_code == 429 and "MCP sessions" in handshake.json()["error"]
            assert "retry-after" in handshake.headers and opened == 64, "a quarter of the 256 handshake sessions"
        # Another client is served on both paths.
        polite = httpx2.post(f"{served.base}/mcp/sessions", headers=bearer(POLITE))
        assert polite.status_code == 201
        async with connect(served.url, token=POLITE) as client:  # the handshake protocol
            assert (await ok(client, "reset"))["try"] == 1
        stateless = {"x-faea-session": polite.json()["session"]}
        async with connect(served.url, token=POLITE, headers=stateless, mode=MODERN) as client:
            assert (await ok(client, "reset"))["try"] == 1


async def test_calls_before_reset_leave_no_session_folder(tmp_path: Path):
    out = tmp_path / "out"
    with serve_http(out) as served:
        for _ in range(20):
            token = httpx2.post(f"{served.base}/mcp/sessions").json()["session"]
            async with connect(served.url, headers={"x-faea-session": token}, mode=MODERN) as client:
                refused = await client.call_tool("get_obs", {})
                assert refused.is_error and "call reset first" in refused.content[0].text
        async with connect(served.url) as client:
            await client.call_tool("check_success", {})
            assert not [p for p in out.iterdir() if p.is_dir()], "no folder for sessions that never reset"
            await ok(client, "reset")
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    calls = [json.loads(line)["tool"] for line in (folder / "tool_calls.jsonl").read_text().splitlines()]
    assert calls == ["check_success", "reset"], "the call made before the folder existed is logged first"
    assert json.loads((folder / "meta.json").read_text())["tool_calls"] == 2


def _closed_within(sock: socket.socket, seconds: float) -> tuple[bool, bytes]:
    """Whether the server closes `sock` within `seconds`, and what it sent before closing."""
    sock.settimeout(seconds)
    received = b""
    try:
        while chunk := sock.recv(4096):
            received += chunk
    except TimeoutError:
        return False, received
    return True, received


def test_a_request_that_does_not_arrive_whole_in_time_is_cut_off(tmp_path: Path):
    with serve_http(tmp_path, "--request-timeout", "1") as served:
        half_headers = socket.create_connection(("127.0.0.1", served.port))
        half_headers.sendall(b"POST /mcp HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # and never the rest
        slow_body = socket.create_connection(("127.0.0.1", served.port))
        head = "POST /mcp HTTP/1.1\r\nHost: 127.0.0.1\r\ncontent-type: application/json\r\ncontent-length: 500\r\n\r\n"
        slow_body.sendall(head.encode() + b'{"jsonrpc": ')  # 12 of 500 bytes
        started = time.monotonic()
        for sock in (half_headers, slow_body):
            closed, answer = _closed_within(sock, 10)
            assert closed and answer.startswith(b"HTTP/1.1 408"), answer
        assert time.monotonic() - started < 5
        reply = httpx2.post(served.url, json=INITIALIZE, headers=JSON_HEADERS, timeout=30)
        assert reply.status_code == 200, "a whole request is served as before"


async def test_a_long_call_outlives_the_request_timeout(tmp_path: Path):
    with serve_http(tmp_path, "--request-timeout", "1", task="slow") as served:
        async with connect(served.url) as client:
            await ok(client, "reset")
            moved = await ok(client, "step", target=[0.25, 0.25, 0.3], gripper=-1, max_steps=100)  # 2 s of steps
    assert moved["steps"] == 100


def test_another_loopback_address_accepts_its_own_host_name(tmp_path: Path):
    with serve_http(tmp_path, "--host", "127.0.0.2") as served:
        url = served.url.replace("127.0.0.1", "127.0.0.2")
        reply = httpx2.post(url, json=INITIALIZE, headers={**JSON_HEADERS, "origin": "http://127.0.0.2"}, timeout=30)
        assert reply.status_code == 200, reply.text


def test_a_session_the_server_ended_is_answered_with_the_reason(tmp_path: Path):
    with serve_http(tmp_path, "--idle-timeout", "1") as served, httpx2.Client(timeout=30) as http:
        opened = http.post(served.url, json=INITIALIZE, headers=JSON_HEADERS)
        session = {
            **JSON_HEADERS,
            "mcp-session-id": opened.headers["mcp-session-id"],
            "mcp-protocol-version": "2025-11-25",
        }
        http.post(served.url, json={"jsonrpc": "2.0", "method": "notifications/initialized"}, headers=session)
        assert http.post(served.url, json=_tool_call("check_success"), headers=session).status_code == 200
        time.sleep(3)  # idle past 1 s; the reaper looks every 0.25 s
        ended = http.post(served.url, json=_tool_call("check_success", 3), headers=session)
    assert ended.status_code == 404
    message = ended.json()["error"]["message"]
    assert message.startswith("Session not found") and "idle for more than 1 s" in message, message
