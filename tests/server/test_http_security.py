"""Remote serving without holes: tokens, the Host/Origin allow-list, and sessions only the server mints.

Every test talks real HTTP to a real `faea serve --transport http` on loopback (a bind to 0.0.0.0
is reached through 127.0.0.1), as an attacker or a careless client would.
"""

from __future__ import annotations

import json
import secrets
import subprocess
from pathlib import Path

import httpx2
import pytest

from faea.server.files import digest
from tests.conftest import faea_command
from tests.server.http_server import MODERN, bearer, call, connect, new_token_session, ok, serve_http

pytestmark = pytest.mark.anyio

TOKEN = "victim-" + secrets.token_urlsafe(24)
OTHER = "attacker-" + secrets.token_urlsafe(24)
INITIALIZE = {
    "jsonrpc": "2.0",
    "id": 1,
    "method": "initialize",
    "params": {"protocolVersion": "2025-11-25", "capabilities": {}, "clientInfo": {"name": "probe", "version": "0"}},
}
CALL = {"jsonrpc": "2.0", "id": 2, "method": "tools/call", "params": {"name": "check_success", "arguments": {}}}
JSON_HEADERS = {"content-type": "application/json", "accept": "application/json, text/event-stream"}


@pytest.fixture
def token_file(tmp_path: Path) -> str:
    path = tmp_path / "tokens"
    path.write_text(f"# one client a line\n{TOKEN}\n{OTHER}\n")
    path.chmod(0o600)
    return str(path)


def _post(url: str, body: dict, **headers: str) -> httpx2.Response:
    return httpx2.post(url, json=body, headers={**JSON_HEADERS, **headers}, timeout=30)


def test_a_non_loopback_bind_without_a_token_is_refused(tmp_path: Path):
    serve = faea_command("serve", "--benchmark", "fake", "--task", "reach", "--transport", "http", "--port", "0")
    done = subprocess.run([*serve, "--host", "0.0.0.0"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "refusing to listen on 0.0.0.0" in done.stderr
    assert "--auth-token-file" in done.stderr and "serving" not in done.stderr
    weak = tmp_path / "weak"
    weak.write_text("changeme\n")
    done = subprocess.run([*serve, "--host", "0.0.0.0", "--auth-token-file", str(weak)], capture_output=True, text=True)
    assert done.returncode == 2 and "too weak" in done.stderr and "serving" not in done.stderr
    done = subprocess.run(
        [*faea_command("serve", "--benchmark", "fake", "--task", "reach"), "--auth-token-file", str(weak)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "are for --transport http" in done.stderr


@pytest.mark.parametrize("host", ["127.0.0.1", "0.0.0.0"])
async def test_with_a_token_every_request_without_it_gets_401(tmp_path: Path, token_file: str, host: str):
    with serve_http(tmp_path, "--host", host, "--auth-token-file", token_file) as served:
        exposed = "reachable from other machines" in served.stderr()
        for headers in ({}, bearer("wrong-" + TOKEN), {"authorization": TOKEN}, bearer(TOKEN + "x")):
            refused = _post(served.url, INITIALIZE, **headers)
            assert refused.status_code == 401 and refused.headers["www-authenticate"].startswith("Bearer")
            assert _post(served.url, CALL, **headers, **{"mcp-protocol-version": MODERN}).status_code == 401
            assert httpx2.post(f"{served.base}/mcp/sessions", headers=headers).status_code == 401
            assert httpx2.get(f"{served.base}/elsewhere", headers=headers).status_code == 401
        assert _post(served.url, INITIALIZE, **bearer(TOKEN)).status_code == 200
        assert httpx2.get(f"{served.base}/elsewhere", headers=bearer(TOKEN)).status_code == 404
        async with connect(served.url, token=OTHER) as client:
            assert (await ok(client, "reset"))["try"] == 1
    assert exposed == (host == "0.0.0.0"), "binding beyond loopback says so"


@pytest.mark.parametrize(
    "options",
    [[], ["--auth-token-file", "{tokens}"], ["--host", "0.0.0.0", "--auth-token-file", "{tokens}"]],
    ids=["loopback", "loopback-token", "exposed-token"],
)
def test_a_foreign_host_or_origin_is_refused_on_every_bind(tmp_path: Path, token_file: str, options: list[str]):
    args = [token_file if o == "{tokens}" else o for o in options]
    extra = ["--allowed-host", "sim.example.com", "--allowed-origin", "https://sim.example.com"]
    with serve_http(tmp_path, *args, *extra) as served:
        auth = bearer(TOKEN) if "--auth-token-file" in options else {}
        modern = {"mcp-protocol-version": MODERN}
        sessions = f"{served.base}/mcp/sessions"
        for evil, status in ({"host": "evil.example.com"}, 421), ({"origin": "http://evil.example.com"}, 403):
            assert _post(served.url, INITIALIZE, **auth, **evil).status_code == status
            assert _post(served.url, CALL, **auth, **modern, **evil).status_code == status
            assert httpx2.post(sessions, headers={**auth, **evil}).status_code == status
        for good in (
            {"host": "sim.example.com"},
            {"host": "sim.example.com:8443"},
            {"origin": "https://sim.example.com"},
        ):
            assert _post(served.url, INITIALIZE, **auth, **good).status_code == 200, good
        assert httpx2.post(sessions, headers={**auth, "host": "sim.example.com"}).status_code == 201


async def test_a_stateless_request_cannot_drive_another_clients_session(tmp_path: Path):
    with serve_http(tmp_path) as served:
        seen: dict[str, str] = {}
        async with connect(served.url, seen=seen) as victim:
            await ok(victim, "reset")
            for _ in range(3):
                await ok(victim, "step", target=[0.1, 0.1, 0.3], gripper=0)
            stolen = seen["id"]
            for headers in ({"mcp-session-id": stolen}, {"x-faea-session": stolen}):
                async with connect(served.url, mode=MODERN, headers=headers) as attacker:
                    failed, text = await call(attacker, "step", target=[0.2, 0.2, 0.3], gripper=0, max_steps=4)
                    assert failed and ("belongs to no session" in text or "not a live session" in text), text
                    assert (await call(attacker, "get_obs"))[0]
            assert (await ok(victim, "get_obs"))["t"] == 3, "the victim's simulator was not touched"
            assert len(served.workers()) == 1, "the attacker started no simulator"


async def test_another_token_cannot_use_a_session_on_either_protocol(tmp_path: Path, token_file: str):
    with serve_http(tmp_path, "--auth-token-file", token_file) as served:
        seen: dict[str, str] = {}
        async with connect(served.url, token=TOKEN, seen=seen) as victim:
            await ok(victim, "reset")
            for _ in range(3):
                await ok(victim, "step", target=[0.1, 0.1, 0.3], gripper=0)
            legacy = {"mcp-session-id": seen["id"], "mcp-protocol-version": "2025-11-25"}
            assert _post(served.url, CALL, **legacy, **bearer(OTHER)).status_code == 404, "the SDK binds it to TOKEN"
            async with connect(served.url, token=OTHER, mode=MODERN, headers={"mcp-session-id": seen["id"]}) as other:
                assert (await call(other, "step", target=[0.2, 0.2, 0.3], gripper=0))[0]
            stateless = await new_token_session(served.base, TOKEN)
            async with connect(served.url, token=TOKEN, mode=MODERN, headers={"x-faea-session": stateless}) as owner:
                await ok(owner, "reset")
            async with connect(served.url, token=OTHER, mode=MODERN, headers={"x-faea-session": stateless}) as other:
                failed, text = await call(other, "get_obs")
                assert failed and "not a live session" in text
                refused = await httpx2.AsyncClient(headers={**bearer(OTHER), "x-faea-session": stateless}).delete(
                    f"{served.base}/mcp/sessions"
                )
                assert refused.status_code == 404, "nor can it end another client's session"
            assert (await ok(victim, "get_obs"))["t"] == 3
            assert len(served.workers()) == 2
        logged = served.stderr()
        assert seen["id"] not in logged and stateless not in logged
        if "Rejecting request for session" in logged:  # the SDK names the session it refused: as a digest
            assert f"<{digest(seen['id'])}>" in logged


async def test_an_invented_session_id_is_refused_and_starts_nothing(tmp_path: Path):
    with serve_http(tmp_path) as served:
        invented = secrets.token_urlsafe(32)
        for body in (INITIALIZE, CALL):
            response = _post(served.url, body, **{"mcp-session-id": invented, "mcp-protocol-version": "2025-11-25"})
            assert response.status_code == 404
        async with connect(served.url, mode=MODERN, headers={"x-faea-session": invented}) as client:
            for tool, arguments in (("reset", {}), ("step", {"target": [0, 0, 0.1], "gripper": 0})):
                failed, text = await call(client, tool, **arguments)
                assert failed and "not a live session" in text
        assert served.workers() == [] and not [p for p in tmp_path.iterdir() if p.is_dir()], "no simulator, no folder"


async def test_session_ids_are_long_random_and_never_written_in_clear(tmp_path: Path):
    ids = []
    with serve_http(tmp_path) as served:
        for _ in range(3):
            seen: dict[str, str] = {}
            async with connect(served.url, seen=seen) as client:
                await ok(client, "reset")
                await call(client, "record", action="start", camera="nope")
            ids.append(seen["id"])
        token = await new_token_session(served.base)
        async with connect(served.url, mode=MODERN, headers={"x-faea-session": token}) as client:
            await ok(client, "reset")
        _post(served.url, CALL, **{"mcp-session-id": ids[0], "host": "evil.example.com:1"})
        logged = served.stderr()
    assert len(set(ids)) == 3 and all(len(i) >= 43 for i in ids), "256-bit ids (43 url-safe characters)"
    written = "".join(p.read_text(errors="replace") for p in tmp_path.rglob("*") if p.is_file())
    for secret in [*ids, token]:
        assert secret not in written and secret not in logged
    lines = [json.loads(line) for p in tmp_path.rglob("tool_calls.jsonl") for line in p.read_text().splitlines()]
    assert {line["session"] for line in lines} >= {digest(f"mcp:{i}") for i in ids}
