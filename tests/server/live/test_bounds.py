"""The live view keeps its bounds and never loses what it was given: connections and bodies bounded, notes
capped and never dropped, timeline entries capped, steering that always releases, every cancelled call's
notice delivered, strict types (the findings of a red team, one test each)."""

from __future__ import annotations

import json
import secrets
import socket
from pathlib import Path
from typing import Any

import anyio
import pytest

from faea.server.live.serving import MAX_VIEW_CONNECTIONS
from faea.server.session.calls import MAX_PENDING_NOTES, NOTE_CHARS_PER_CALL
from tests.conftest import call_error, call_ok, import_or_skip
from tests.server.http_server import connect, ok, serve_http, view_url
from tests.server.live.viewing import fetch, held_until_resumed, operator, viewed

pytestmark = pytest.mark.anyio

TOKENS = ["first-" + secrets.token_urlsafe(24), "second-" + secrets.token_urlsafe(24)]


@pytest.fixture
def token_file(tmp_path: Path) -> Path:
    path = tmp_path / "tokens"
    path.write_text("\n".join(TOKENS) + "\n")
    path.chmod(0o600)
    return path


def _half_open(port: int, count: int) -> list[socket.socket]:
    """`count` connections to the view that send half a request and wait."""
    opened = []
    for _ in range(count):
        sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        sock.sendall(b"GET /api/sessions HTTP/1.1\r\nHost: 127.0.0.1")
        opened.append(sock)
    return opened


def _answer(sock: socket.socket, timeout: float) -> bytes:
    sock.settimeout(timeout)
    try:
        return sock.recv(200)
    except (TimeoutError, OSError):
        return b""


async def test_half_open_view_connections_leave_the_mcp_server_its_descriptors(tmp_path: Path, token_file: Path):
    # M1: under ulimit -n 256, 300 half-open view connections once made the MCP server fail accept().
    with serve_http(tmp_path / "out", "--auth-token-file", str(token_file), "--view", open_files=256) as served:
        port = int(view_url(served).rstrip("/").rsplit(":", 1)[1])
        sockets = await anyio.to_thread.run_sync(lambda: _half_open(port, 300))
        try:
            async with connect(served.url, token=TOKENS[1]) as client:  # another token's new session
                assert (await ok(client, "reset"))["try"] == 1
            answers = [await anyio.to_thread.run_sync(lambda s=s: _answer(s, 0.2)) for s in sockets]
            busy = sum(a.startswith(b"HTTP/1.1 503") for a in answers)
            assert busy >= 300 - MAX_VIEW_CONNECTIONS, "connections past the cap are refused at once"
        finally:
            for sock in sockets:
                sock.close()
        status, _ = await fetch(view_url(served) + "api/sessions")
        assert status == 200, "the view serves again once they are gone"


def _post_raw(port: int, head: bytes, body: bytes, chunks: int) -> bytes:
    """Send `head`, then `body` `chunks` times (stopping if the server answers), and read the answer."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=20)
    try:
        sock.sendall(head)
        for _ in range(chunks):
            try:
                sock.sendall(body)
            except OSError:  # the server answered and closed: the rest is never read
                break
        return _answer(sock, 20)
    finally:
        sock.close()


async def test_a_body_past_the_limit_is_refused_while_it_arrives(tmp_path: Path):
    # M2: a 200 MB note was read whole before its size was checked.
    async with viewed(tmp_path) as (client, url, _):
        await call_ok(client, "reset")
        port = int(url.rstrip("/").rsplit(":", 1)[1])
        auth = operator(url)["authorization"].encode()
        start = b"POST /api/sessions/current/note HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nAuthorization: %s\r\n" % (
            port,
            auth,
        )
        declared = start + b"content-type: application/json\r\ncontent-length: 209715200\r\n\r\n"
        answer = await anyio.to_thread.run_sync(lambda: _post_raw(port, declared, b"a" * 65536, 3))
        assert answer.startswith(b"HTTP/1.1 413"), answer
        chunked = start + b"content-type: application/json\r\ntransfer-encoding: chunked\r\n\r\n"
        chunk = b"10000\r\n" + b"a" * 65536 + b"\r\n"
        answer = await anyio.to_thread.run_sync(lambda: _post_raw(port, chunked, chunk, 3000))  # up to 196 MB
        assert answer.startswith(b"HTTP/1.1 413"), "an undeclared length is counted as it comes"
        assert "operator_notes" not in await call_ok(client, "get_obs")


async def test_notes_past_the_cap_are_refused_and_none_is_ever_dropped(tmp_path: Path):
    # M3: 400 notes made one result too large for the SDK client, and were then marked delivered.
    async with viewed(tmp_path) as (client, url, _):
        await call_ok(client, "reset")
        sent = [f"note {i}: " + "x" * 1200 for i in range(MAX_PENDING_NOTES)]
        for text in sent:
            assert (await fetch(url + "api/sessions/current/note", {"text": text}))[0] == 200
        status, answer = await fetch(url + "api/sessions/current/note", {"text": "one more"})
        assert status == 429 and f"{MAX_PENDING_NOTES} notes already wait" in answer["error"]
        received: list[str] = []
        for _ in range(10):
            notes = (await call_ok(client, "get_obs")).get("operator_notes") or []
            assert sum(len(n) for n in notes) <= NOTE_CHARS_PER_CALL, "one result carries a bounded share"
            received += notes
        assert received == sent, "every note arrives, once, in order"
        assert (await fetch(url + "api/sessions/current/note", {"text": "one more"}))[0] == 200
        status, answer = await fetch(url + "api/sessions/current/note", {"text": ["not", "text"]})
        assert status == 400 and "characters of text" in answer["error"], "a note is a string, never its str()"


async def test_huge_arguments_are_capped_on_the_timeline(tmp_path: Path):
    # M4: refused calls with 3.5 MB arguments were kept whole, and every page load downloaded them.
    async with viewed(tmp_path) as (client, url, _):
        await call_ok(client, "reset")
        for _ in range(5):
            await call_error(client, "get_obs", camera="c" * 3_500_000)
        _, snapshot = await fetch(url + "api/sessions/current")
        assert len(json.dumps(snapshot)) < 100_000
        assert [c["tool"] for c in snapshot["timeline"]] == ["reset"] + ["get_obs"] * 5
        assert "more characters" in snapshot["timeline"][-1]["arguments"]["camera"]


async def test_pausing_twice_still_releases_the_waiting_call(tmp_path: Path):
    # M5: a second pause replaced the event the waiting call held, so resume never released it.
    async with viewed(tmp_path) as (client, url, _):
        await call_ok(client, "reset")
        assert (await fetch(url + "api/sessions/current/pause", {}))[0] == 200

        async def pause_again() -> None:
            assert (await fetch(url + "api/sessions/current/pause", {}))[0] == 200

        async def resume() -> None:
            assert (await fetch(url + "api/sessions/current/resume", {}))[0] == 200

        await held_until_resumed(client, "get_obs", resume, pause_again)


async def test_a_paused_call_past_the_idle_timeout_is_told_so_and_the_session_lives(tmp_path: Path):
    async with viewed(tmp_path, idle_timeout=2.0) as (client, url, registry):
        state = (await call_ok(client, "reset"))["state"]
        await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=4)
        assert (await fetch(url + "api/sessions/current/pause", {}))[0] == 200
        with anyio.fail_after(20):
            refusal = await call_error(client, "get_obs")
        assert "paused this session" in refusal and "Call get_obs again" in refusal
        assert (await fetch(url + "api/sessions/current/resume", {}))[0] == 200
        assert (await call_ok(client, "get_obs"))["t"] == 4, "the same session and try go on"
        assert len(registry) == 1


async def test_every_back_to_back_cancelled_call_is_told(tmp_path: Path):
    async with viewed(tmp_path, task="slow") as (client, _, _):  # 20 ms a control step
        state = (await call_ok(client, "reset"))["state"]
        for _ in range(10):
            with anyio.move_on_after(0.3) as waited:
                await client.call_tool("step", {"target": state["goal_pos"], "gripper": -1, "max_steps": 100})
            assert waited.cancelled_caught
        obs = await call_ok(client, "get_obs")
    notices = obs["cancelled_calls"]
    assert len(notices) == 10 and all(n["tool"] == "step" and n["steps_run"] > 0 for n in notices)
    assert sum(n["steps_run"] for n in notices) == obs["t"], "every step that ran is accounted for"


async def _skill_ended_by_the_operator(client: Any, url: str, skill: str, arguments: dict[str, str]) -> dict:
    """Start `skill`, end the try from the view while it runs: its result, once the skill stopped."""
    outcome: dict[str, Any] = {}

    async def run() -> None:
        outcome["result"] = await client.call_tool(skill, arguments)

    async with anyio.create_task_group() as tasks:
        tasks.start_soon(run)
        await anyio.sleep(0.5)  # a pick on the slow fake task runs 44 control steps at least: 0.88 s
        assert "result" not in outcome, "the skill finished before the operator could end the try"
        assert (await fetch(url + "api/sessions/current/end-try", {}))[0] == 200
    result = outcome["result"]
    assert not result.is_error, result.content[0].text
    answer = json.loads(result.content[0].text)
    assert answer["outcome"] == "failed" and answer["reason"] == "try_ended" and "reset" in answer["next"], answer
    return answer


async def test_ending_a_try_stops_a_running_skill_and_refuses_the_next(tmp_path: Path):
    # M6: end this try refused `step` but not the skill tools (`pick` ran 153 more steps).
    async with viewed(tmp_path, task="slow", tools="skills") as (client, url, _):
        await call_ok(client, "reset")
        stopped = await _skill_ended_by_the_operator(client, url, "pick", {"object": "cube"})
        t = (await call_ok(client, "get_obs"))["t"]
        assert t == stopped["t"] == stopped["steps"] and 0 < t < 100, "it stopped at its next control step"
        for skill, arguments in (("pick", {"object": "cube"}), ("push", {"object": "cube", "target": "goal"})):
            assert "operator ended this try" in await call_error(client, skill, **arguments)
        assert (await call_ok(client, "get_obs"))["t"] == t, "nothing moved after the try was ended"
        await call_ok(client, "reset")
        assert (await call_ok(client, "pick", object="cube"))["steps"] > 0


async def test_ending_a_libero_try_stops_a_running_pick(tmp_path: Path):
    import_or_skip("libero", "LIBERO (faea[libero]) is not installed")
    async with viewed(tmp_path, benchmark="libero", task="libero_object/0", seed=5, tools="skills") as (
        client,
        url,
        _,
    ):
        await call_ok(client, "reset")
        stopped = await _skill_ended_by_the_operator(client, url, "pick", {"object": "alphabet_soup_1"})
        t = (await call_ok(client, "get_obs"))["t"]
        assert t == stopped["t"], "its steps count, and it stopped there"
        assert "operator ended this try" in await call_error(client, "pick", object="alphabet_soup_1")
        assert (await call_ok(client, "get_obs"))["t"] == t


async def test_a_note_without_a_session_goes_to_the_one_being_watched(tmp_path: Path):
    with serve_http(tmp_path / "out", "--view") as served:
        async with connect(served.url) as first, connect(served.url) as second:
            await ok(first, "reset")
            await ok(second, "reset", seed=1)
            url = view_url(served)
            status, answer = await fetch(url + "api/sessions/current/note", {"text": "who?"})
            assert status == 400 and "2 sessions are live here" in answer["error"], "never a guess"
            _, listing = await fetch(url + "api/sessions")
            watched = next(s for s in listing["sessions"] if s["seed"] == 0)
            stream = await anyio.to_thread.run_sync(lambda: watch_one(url, watched["id"]))
            try:
                status, answer = await fetch(url + "api/sessions/current/note", {"text": "you"})
                assert status == 200 and answer["session"] == watched["id"]
            finally:
                stream.close()
            assert (await ok(first, "get_obs"))["operator_notes"] == ["you"]
            assert "operator_notes" not in await ok(second, "get_obs")


def watch_one(url: str, session_id: str) -> Any:
    from tests.server.live.viewing import EventStream

    return EventStream(f"{url}api/sessions/{session_id}/events")


async def test_one_client_cannot_hold_every_simulator_while_another_asks(tmp_path: Path, token_file: Path):
    # M8: with --max-sessions 4, one token held all four.
    with serve_http(tmp_path / "out", "--auth-token-file", str(token_file), "--max-sessions", "2") as served:
        async with connect(served.url, token=TOKENS[0]) as one, connect(served.url, token=TOKENS[0]) as two:
            await ok(one, "reset")
            failed = await two.call_tool("reset", {})
            assert failed.is_error and "its share (--max-client-slots 1" in failed.content[0].text
            async with connect(served.url, token=TOKENS[1]) as other:
                assert (await ok(other, "reset"))["try"] == 1, "the other client gets the slot left"
    with serve_http(
        tmp_path / "out2", "--auth-token-file", str(token_file), "--max-sessions", "2", "--max-client-slots", "2"
    ) as served:
        async with connect(served.url, token=TOKENS[0]) as one, connect(served.url, token=TOKENS[0]) as two:
            await ok(one, "reset")
            assert (await ok(two, "reset"))["try"] == 1, "the share is the operator's to set"


async def test_a_note_in_a_result_whose_client_cancelled_it_late_goes_out_again(tmp_path: Path):
    # The cancel came after the result was sent (MCP's own race): its client never read the note in it.
    import httpx2

    from tests.server.test_http_limits import INITIALIZE, JSON_HEADERS

    def call(request_id: int, tool: str) -> dict:
        return {"jsonrpc": "2.0", "id": request_id, "method": "tools/call", "params": {"name": tool, "arguments": {}}}

    def answer(response: Any) -> dict:
        text = response.text
        data = json.loads(text.split("data: ", 1)[1].split("\n", 1)[0]) if text.startswith("event") else response.json()
        return json.loads(data["result"]["content"][0]["text"])

    with serve_http(tmp_path / "out", "--view") as served, httpx2.Client(timeout=30) as http:
        opened = http.post(served.url, json=INITIALIZE, headers=JSON_HEADERS)
        session = {
            **JSON_HEADERS,
            "mcp-session-id": opened.headers["mcp-session-id"],
            "mcp-protocol-version": "2025-11-25",
        }
        http.post(served.url, json={"jsonrpc": "2.0", "method": "notifications/initialized"}, headers=session)
        answer(http.post(served.url, json=call(2, "reset"), headers=session))
        url = view_url(served)
        assert (await fetch(url + "api/sessions/current/note", {"text": "look left"}))[0] == 200
        assert answer(http.post(served.url, json=call(3, "get_obs"), headers=session))["operator_notes"] == [
            "look left"
        ]
        cancel = {"jsonrpc": "2.0", "method": "notifications/cancelled", "params": {"requestId": 3}}
        assert http.post(served.url, json=cancel, headers=session).status_code == 202
        assert answer(http.post(served.url, json=call(4, "get_obs"), headers=session))["operator_notes"] == [
            "look left"
        ]
        assert "operator_notes" not in answer(http.post(served.url, json=call(5, "get_obs"), headers=session))
