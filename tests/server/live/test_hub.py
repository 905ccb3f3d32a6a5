"""The live view's sessions: frames only while watched, the timeline as calls happen, and steering
(notes once, pause, end this try), through the real server, its real view and a real HTTP client."""

from __future__ import annotations

import json
from pathlib import Path

import anyio
import pytest

from faea.server.replay import replay
from tests.conftest import call_error, call_ok, session_dir
from tests.server.live.viewing import fetch, held_until_resumed, viewed, watch

pytestmark = pytest.mark.anyio


def _live(registry):
    (live,) = registry.live.sessions.values()
    return live


async def _wait_for(condition, timeout: float = 10.0) -> None:
    with anyio.fail_after(timeout):
        while not condition():
            await anyio.sleep(0.05)


async def test_frames_are_rendered_only_while_somebody_watches(tmp_path: Path):
    async with viewed(tmp_path) as (client, url, registry):
        state = (await call_ok(client, "reset"))["state"]
        await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=30)
        live = _live(registry)
        assert live.frame is None and live.session.worker.watch is None, "nobody watches: nothing is rendered"
        stream = await watch(url)
        try:
            await call_ok(client, "step", target=state["goal_pos"], gripper=-1, max_steps=40)
            frame = (await stream.next("frame"))["frame"]
            assert frame["camera"] == "top" and frame["t"] > 0
            status, png = await fetch(url + "api/sessions/current/frame.png")
            assert status == 200 and png[:8] == b"\x89PNG\r\n\x1a\n"
        finally:
            stream.close()
        await _wait_for(lambda: live.watchers == 0 and live.session.worker.watch is None)


async def test_the_timeline_grows_with_each_call_and_shows_errors(tmp_path: Path):
    async with viewed(tmp_path) as (client, url, _):
        await call_ok(client, "reset")
        stream = await watch(url)
        try:
            await call_ok(client, "get_obs")
            started, ended = (await stream.next("call"))["call"], (await stream.next("call"))["call"]
            assert started["tool"] == ended["tool"] == "get_obs" and started["running"] and not ended["running"]
            await call_error(client, "get_obs", camera="nope")
            await stream.next("call")
            failed = (await stream.next("call"))["call"]
            assert "unknown camera" in failed["error"]
        finally:
            stream.close()
        _, snapshot = await fetch(url + "api/sessions/current")
        assert [c["tool"] for c in snapshot["timeline"]] == ["reset", "get_obs", "get_obs"]
        assert snapshot["status"]["instruction"] and snapshot["status"]["tries"][0]["try"] == 1


async def test_a_note_reaches_the_agents_next_result_once_and_is_logged(tmp_path: Path):
    async with viewed(tmp_path) as (client, url, _):
        await call_ok(client, "reset")
        status, answer = await fetch(url + "api/sessions/current/note", {"text": "grasp lower"})
        assert status == 200 and answer["status"]["notes_pending"] == ["grasp lower"]
        assert (await call_ok(client, "get_obs"))["operator_notes"] == ["grasp lower"]
        assert "operator_notes" not in await call_ok(client, "check_success"), "delivered once"
    folder = session_dir(tmp_path)
    logged = [json.loads(line) for line in (folder / "tool_calls.jsonl").read_text().splitlines()]
    assert [c.get("operator_notes") for c in logged] == [None, ["grasp lower"], None]
    assert json.loads((folder / "meta.json").read_text())["operator_notes"] == 1


async def test_pause_holds_the_next_call_until_resume(tmp_path: Path):
    async with viewed(tmp_path) as (client, url, _):
        await call_ok(client, "reset")
        assert (await fetch(url + "api/sessions/current/pause", {}))[0] == 200

        async def resume() -> None:
            assert (await fetch(url + "api/sessions/current/resume", {}))[0] == 200

        await held_until_resumed(client, "get_obs", resume)


async def test_ending_a_try_refuses_its_steps_until_a_reset(tmp_path: Path):
    async with viewed(tmp_path) as (client, url, _):
        state = (await call_ok(client, "reset"))["state"]
        assert (await fetch(url + "api/sessions/current/end-try", {}))[0] == 200
        refusal = await call_error(client, "step", target=state["cube_pos"], gripper=-1, max_steps=5)
        assert "operator ended this try" in refusal and "reset" in refusal
        assert (await call_ok(client, "get_obs"))["t"] == 0, "observing still works"
        await call_ok(client, "reset")
        assert (await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=5))["t"] == 5


async def test_the_view_refuses_other_hosts_origins_and_bad_steering(tmp_path: Path):
    async with viewed(tmp_path) as (client, url, _):
        await call_ok(client, "reset")
        assert (await fetch(url + "api/sessions", headers={"host": "evil.example:80"}))[0] == 421
        status, answer = await fetch(url + "api/sessions/current/pause", {}, {"origin": "http://evil.example"})
        assert status == 403 and "another origin" in answer["error"]
        assert (await fetch(url + "api/sessions/current/pause", "x", {"content-type": "text/plain"}))[0] == 415
        status, answer = await fetch(url + "api/sessions/current/explode", {})
        assert status == 400 and "valid: note, pause" in answer["error"]
        status, answer = await fetch(url + "api/sessions/current/note", {"text": "  "})
        assert status == 400 and "1 to 2000 characters" in answer["error"]
        status, answer = await fetch(url + "api/sessions/current/camera", {"camera": "nope"})
        assert status == 400 and "valid cameras: top" in answer["error"]
        status, answer = await fetch(url + "api/sessions/feedfeedfeed")
        assert status == 404 and "sessions:" in answer["error"]
        assert "operator_notes" not in await call_ok(client, "get_obs"), "nothing refused reached the agent"


async def test_watching_never_changes_the_simulation(tmp_path: Path):
    # The same actions, watched (frames rendered between control steps) and not: the same states, and
    # the watched session's episode replays to success at the same step.
    finals = []
    for watched in (False, True):
        async with viewed(tmp_path / str(watched), benchmark="metaworld", task="reach-v3") as (client, url, _):
            state = (await call_ok(client, "reset", seed=7))["state"]
            stream = await watch(url) if watched else None
            above = [state["goal_pos"][0], state["goal_pos"][1], state["goal_pos"][2] + 0.05]
            await call_ok(client, "step", target=above, gripper=-1, max_steps=150)
            result = await call_ok(client, "step", target=state["goal_pos"], gripper=-1, max_steps=150)
            if stream is not None:
                while (await stream.next("frame"))["frame"]["t"] == 0:  # the idle frame of the reset's scene
                    pass
                stream.close()
            finals.append(result["state"])
            assert result["success"]
    assert finals[0] == finals[1]
    episode = json.loads((session_dir(tmp_path / "True") / "episode.json").read_text())
    report = await replay(episode)
    assert report["success"] and report["success_step"] == episode["steps"]


async def test_an_http_servers_view_lists_its_sessions_and_steers_each_apart(tmp_path: Path):
    import re

    from tests.server.http_server import connect, ok, serve_http

    with serve_http(tmp_path, "--view") as served:
        async with connect(served.url) as first, connect(served.url) as second:
            await ok(first, "reset")
            await ok(second, "reset", seed=1)
            url = re.search(r"view: (http://\S+/)", served.stderr()).group(1)
            _, listing = await fetch(url + "api/sessions")
            sessions = listing["sessions"]
            assert len(sessions) == 2 and len({s["id"] for s in sessions}) == 2 and all(s["live"] for s in sessions)
            status, _ = await fetch(f"{url}api/sessions/{sessions[0]['id']}/note", {"text": "only you"})
            assert status == 200
            notes = [(await ok(client, "get_obs")).get("operator_notes") for client in (first, second)]
            assert sorted(notes, key=str) == sorted([["only you"], None], key=str), "one session's note is its own"


async def test_ending_a_try_stops_a_running_step_which_its_client_still_reads(tmp_path: Path):
    async with viewed(tmp_path, task="slow") as (client, url, _):  # 20 ms a control step
        state = (await call_ok(client, "reset"))["state"]
        outcome = {}

        async def long_step() -> None:
            outcome["step"] = await call_ok(client, "step", target=state["goal_pos"], gripper=-1, max_steps=300)

        async with anyio.create_task_group() as tasks:
            tasks.start_soon(long_step)
            await anyio.sleep(1.0)
            assert (await fetch(url + "api/sessions/current/end-try", {}))[0] == 200
        step = outcome["step"]
        assert step["stopped_by"] == "operator" and 0 < step["t"] < 300, "it stopped at a control step, and said who"
        following = await call_ok(client, "get_obs")
        assert following["t"] == step["t"] and "cancelled_calls" not in following, "its client saw that result"
        refusal = await call_error(client, "step", target=state["goal_pos"], gripper=-1)
        assert "operator ended this try" in refusal
