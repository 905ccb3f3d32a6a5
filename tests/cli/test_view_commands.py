"""`faea note` against a served session's live view, and `faea view` over finished session and batch
folders (the page in a real browser), as a user runs them."""

from __future__ import annotations

import json
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import anyio
import pytest
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from faea.agent_config import serve_args
from tests.conftest import call_ok, faea_command, session_dir
from tests.server.live.test_page import ROWS, Page, browser
from tests.server.live.viewing import base_of, browser_link, fetch, request

pytestmark = pytest.mark.anyio


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def note(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(faea_command("note", *args), capture_output=True, text=True, timeout=60)


async def _wait_for_view(url: str) -> None:
    with anyio.fail_after(60):
        while True:
            try:
                if (await fetch(url + "api/sessions"))[0] == 200:
                    return
            except OSError:
                pass
            await anyio.sleep(0.2)


async def test_faea_note_reaches_the_agent_of_a_served_session(tmp_path: Path):
    port = _free_port()
    url = f"http://127.0.0.1:{port}/"
    command, *args = serve_args("fake", "pick-place", session_dir=tmp_path / "session", view_port=port)
    async with Client(StdioServerParameters(command=command, args=args)) as client:
        await call_ok(client, "reset")
        await _wait_for_view(url)
        done = await anyio.to_thread.run_sync(lambda: note(url, "the", "cube", "is", "left"))
        assert done.returncode == 0 and "note queued for session" in done.stdout, done.stderr
        assert (await call_ok(client, "get_obs"))["operator_notes"] == ["the cube is left"]
        refused = await anyio.to_thread.run_sync(lambda: note(url, "--session", "nope", "hello"))
        assert refused.returncode == 2 and "no session 'nope'" in refused.stderr
    gone = note(url, "anyone?")
    assert gone.returncode == 2 and f"no view answers at http://127.0.0.1:{port}" in gone.stderr


def _serve_folder(folder: Path) -> tuple[subprocess.Popen[str], str]:
    process = subprocess.Popen(faea_command("view", str(folder)), stderr=subprocess.PIPE, text=True)
    assert process.stderr is not None
    for line in process.stderr:
        if line.startswith("view: "):  # a one-time login link
            return process, base_of(line.split()[1])
    raise AssertionError(f"faea view printed no view: line (exit {process.wait()})")


async def _recorded_session(out: Path) -> Path:
    from tests.conftest import connect

    async with connect(out) as client:
        state = (await call_ok(client, "reset"))["state"]
        await call_ok(client, "record", action="start")
        await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=60)
        await call_ok(client, "record", action="stop")
        await call_ok(client, "check_success")
    return session_dir(out)


async def test_faea_view_shows_a_finished_sessions_timeline_and_seeks_its_video(tmp_path: Path):
    folder = await _recorded_session(tmp_path / "out")
    process, url = _serve_folder(folder)
    driver = await anyio.to_thread.run_sync(browser)
    page = Page(driver)
    try:
        await page.run(lambda: driver.get(browser_link(url)))
        logged = (folder / "tool_calls.jsonl").read_text().splitlines()
        assert await page.until(f"{ROWS} === {len(logged)}"), "every logged call is on the timeline"
        assert await page.value("document.getElementById('live-pill').textContent") == "finished"
        assert await page.value("document.getElementById('steer').style.display") == "none"
        await page.run(lambda: driver.find_elements("css selector", "#timeline tr")[2].click())  # the step
        assert await page.until("document.getElementById('replay-video').style.display === 'block'")
        assert await page.until("document.getElementById('replay-video').currentTime > 0"), "seeked to the step"
        status, answer = await anyio.to_thread.run_sync(
            lambda: request(url + "api/sessions/current/note", {"text": "x"})
        )
        assert status == 400 and "finished" in answer["error"]
    finally:
        await anyio.to_thread.run_sync(driver.quit)
        process.terminate()
        process.wait(timeout=30)


async def test_faea_view_gives_a_batchs_overview_and_links_its_runs(tmp_path: Path):
    session = await _recorded_session(tmp_path / "out")
    batch = tmp_path / "batch"
    run = batch / "fake" / "pick-place" / "seed-0"
    shutil.copytree(session, run / "server")
    (run / "meta.json").write_text(
        json.dumps({"finished": True, "success": False, "stop_reason": "gave up", "wall_s": 60})
    )
    manifest = {"benchmark": "fake", "tasks": ["pick-place", "reach"], "seeds": [0], "agent": "scripted"}
    (batch / "batch.json").write_text(json.dumps(manifest))
    process, url = _serve_folder(batch)
    try:
        status, listing = await fetch(url + "api/sessions")
        assert status == 200 and listing["batch"]["planned"] == 2 and listing["batch"]["done"] == 1
        assert listing["batch"]["solved"] == 0 and listing["batch"]["eta_min"] == 1.0
        (only,) = listing["sessions"]
        assert only["id"] == "fake-pick-place-seed-0" and only["calls"] == 5
    finally:
        process.terminate()
        process.wait(timeout=30)


async def test_faea_view_replays_a_successful_try_without_a_recording(tmp_path: Path):
    from tests.conftest import connect
    from tests.server.test_replay import _solve_fake

    async with connect(tmp_path / "out") as client:
        await _solve_fake(client)  # no recording: its frames come by replay
    folder = session_dir(tmp_path / "out")
    process, url = _serve_folder(folder)
    driver = await anyio.to_thread.run_sync(browser)
    page = Page(driver)
    try:
        last = json.loads((folder / "episodes" / "try-1.json").read_text())["steps"]  # the whole try
        frames = {}
        for t in (last, 2, last, 10_000):
            status, png = await fetch(f"{url}api/sessions/current/replay.png?try=1&t={t}")
            assert status == 200 and png[:4] == b"\x89PNG", png
            frames.setdefault(t, png)
        assert frames[2] != frames[last], "the scene moved between step 2 and the last"
        assert frames[10_000] == frames[last], "a step past the episode shows its last"
        status, again = await fetch(f"{url}api/sessions/current/replay.png?try=1&t={last}")
        assert again == frames[last], "going back and forth replays to the same scene"
        status, answer = await fetch(f"{url}api/sessions/current/replay.png?try=2&t=5")
        assert status == 404 and "no episode to replay" in answer["error"]
        await page.run(lambda: driver.get(browser_link(url)))
        assert await page.until(f"{ROWS} === 4")
        await page.run(lambda: driver.find_elements("css selector", "#timeline tr")[1].click())  # the first step
        assert await page.until(
            "document.getElementById('frame').dataset.replayed === '1:' + document.querySelectorAll('#timeline tr')[1].children[2].textContent"
        )
        assert await page.until("document.getElementById('frame').naturalWidth === 320"), "the replayed frame shows"
    finally:
        await anyio.to_thread.run_sync(driver.quit)
        process.terminate()
        process.wait(timeout=30)


def test_faea_view_refuses_a_folder_without_sessions(tmp_path: Path):
    done = subprocess.run(faea_command("view", str(tmp_path)), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "holds no session" in done.stderr
    assert sys.executable


def test_a_taken_view_port_is_refused_before_serving():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        done = subprocess.run(
            faea_command("serve", "--benchmark", "fake", "--task", "reach", "--view-port", port),
            capture_output=True,
            text=True,
            timeout=60,
            stdin=subprocess.DEVNULL,
        )
    assert done.returncode == 2 and f"cannot listen on 127.0.0.1:{port}" in done.stderr and "--view-port" in done.stderr
    assert done.stdout == "", "nothing on the MCP channel"


async def test_a_batchs_in_process_runs_show_on_one_live_view(tmp_path: Path):
    from faea.launcher.batch import run_batch, select_tasks
    from faea.launcher.engines import LocalEngine
    from faea.launcher.run import RunRequest
    from faea.server.live.hub import LiveHub

    hub = LiveHub()
    tasks = select_tasks("fake", ["pick-place", "reach"])
    async with LocalEngine(2) as engine:
        engine.live = hub
        await run_batch(RunRequest("fake", "reach", agent="scripted"), tasks, [0, 1], tmp_path, 2, engine=engine)
    shown = sorted((s["task"], s["seed"], s["success"]) for s in (live.summary() for live in hub.sessions.values()))
    assert shown == [("pick-place", 0, True), ("pick-place", 1, True), ("reach", 0, True), ("reach", 1, True)]
    assert all(live.timeline[0]["tool"] == "reset" and not live.live for live in hub.sessions.values())


def test_faea_batch_view_serves_its_page_and_refuses_ray(tmp_path: Path):
    command = ("batch", "--benchmark", "fake", "--tasks", "reach", "--seeds", "0", "--agent", "scripted")
    done = subprocess.run(
        faea_command(*command, "--out", str(tmp_path / "b"), "--view"), capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and "view: http://127.0.0.1:" in done.stderr, done.stderr[-2000:]
    ray = subprocess.run(
        faea_command(*command, "--engine", "ray", "--view"), capture_output=True, text=True, timeout=120
    )
    assert ray.returncode == 2 and "--view is for the local engine" in ray.stderr


CONTRAST = """
const img = document.getElementById('frame'), video = document.getElementById('replay-video');
const shown = img.style.display !== 'none' ? img : video;
const width = shown === img ? img.naturalWidth : video.videoWidth, height = shown === img ? img.naturalHeight : video.videoHeight;
if (shown.style.display === 'none' || !width || (shown === img ? !img.complete : video.readyState < 2)) return 0;
const canvas = document.createElement('canvas');
canvas.width = width; canvas.height = height;
const context = canvas.getContext('2d');
context.drawImage(shown, 0, 0);
const data = context.getImageData(0, 0, canvas.width, canvas.height).data;
let low = 765, high = 0;
for (let i = 0; i < data.length; i += 4) { const v = data[i] + data[i + 1] + data[i + 2]; low = Math.min(low, v); high = Math.max(high, v); }
return high - low;
"""  # the shown frame's (image or video) brightest minus its darkest pixel: 0 for a blank (or missing) one


async def _failed_session(out: Path) -> Path:
    """Two failed tries on the fake pick-place, no recording."""
    from tests.conftest import connect

    async with connect(out) as client:
        for target in ([0.1, 0.0, 0.2], [0.0, 0.1, 0.25]):
            await call_ok(client, "reset", seed=2)
            await call_ok(client, "step", target=target, gripper=-1, max_steps=12)
            await call_ok(client, "check_success")
    return session_dir(out)


async def test_faea_view_opens_a_failed_run_on_the_end_of_its_last_try(tmp_path: Path):
    session = await _failed_session(tmp_path / "out")
    run = tmp_path / "run"
    shutil.copytree(session, run / "server")
    (run / "meta.json").write_text(json.dumps({"finished": True, "success": False, "stop_reason": "tries_exhausted"}))
    (run / "server" / "episodes" / "try-1.json").unlink()  # a try whose frames cannot be had
    process, url = _serve_folder(run)
    driver = await anyio.to_thread.run_sync(browser)
    page = Page(driver)
    try:
        await page.run(lambda: driver.get(browser_link(url)))
        assert await page.until(CONTRAST.strip().replace("\n", " ").join(["(() => {", "})()"]), 60) > 30, "not blank"
        note = await page.value("document.getElementById('frame-note').textContent")
        assert note == "by deterministic replay of try 2 (the end of try 2)", note
        assert await page.value("document.getElementById('frame-t').textContent") == "12"
        await page.run(lambda: driver.find_elements("css selector", "#timeline tr")[1].click())  # try 1's step
        assert await page.until("document.getElementById('frame-why').style.display === 'block'")
        why = await page.value("document.getElementById('frame-why').textContent")
        assert why == "try 1 cannot be shown: it was not recorded, and its episode (episodes/try-1.json) is missing"
        assert not [e for e in await page.run(lambda: driver.get_log("browser")) if "Uncaught" in e["message"]]
    finally:
        await anyio.to_thread.run_sync(driver.quit)
        process.terminate()
        process.wait(timeout=30)


async def test_faea_view_of_a_parent_folder_lists_its_sessions_runs_and_batches(tmp_path: Path):
    parent = tmp_path / "runs"
    session = await _failed_session(parent)
    run = parent / "fake" / "pick-place" / "seed-0"
    shutil.copytree(session, run / "server")
    (run / "meta.json").write_text(json.dumps({"finished": True, "success": False}))
    batch_run = parent / "batch-1" / "fake" / "pick-place" / "seed-0"
    shutil.copytree(run, batch_run)
    manifest = {"benchmark": "fake", "tasks": ["pick-place"], "seeds": [0, 1], "agent": "scripted"}
    (parent / "batch-1" / "batch.json").write_text(json.dumps(manifest))
    process, url = _serve_folder(parent)
    try:
        status, listing = await fetch(url + "api/sessions")
        assert status == 200
        folders = sorted(s["folder"] for s in listing["sessions"])
        assert folders == sorted(["batch-1/fake/pick-place/seed-0", "fake/pick-place/seed-0", session.name])
        assert all(s["task"] == "pick-place" and not s["live"] for s in listing["sessions"])
        (batch,) = listing["batch"]["batches"]
        assert (batch["folder"], batch["planned"], batch["done"]) == ("batch-1", 2, 1)
        status, one = await fetch(url + f"api/sessions/{listing['sessions'][0]['id']}")
        assert status == 200 and [v["source"] for v in one["status"]["try_views"]] == ["replay", "replay"]
    finally:
        process.terminate()
        process.wait(timeout=30)


async def test_faea_run_view_linger_answers_after_the_run(tmp_path: Path):
    """`faea run --view-linger`: after the run the view answers (the run's session, finished, and the film
    of its failed try), `faea note` is refused in words, and Ctrl-C ends it with the run's exit status.
    (An open page following the hand-over: tests/launcher/test_view_linger.py.)"""
    import threading

    command = ("run", "--benchmark", "fake", "--task", "pick-place", "--agent", "scripted", "--out", str(tmp_path))
    limits = ("--max-episode-steps", "5", "--max-tries", "1", "--view-linger", "120")  # Ctrl-C ends it sooner
    process = subprocess.Popen(
        faea_command(*command, *limits), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lines: list[str] = []
    assert process.stderr is not None
    threading.Thread(target=lambda: lines.extend(process.stderr or []), daemon=True).start()
    try:
        with anyio.fail_after(120):
            while not (over := [line for line in lines if "the run is over; its view stays at" in line]):
                assert process.poll() is None, "".join(lines)
                await anyio.sleep(0.1)
        link = over[0].split("stays at ")[1].split()[0]
        url = base_of(link)
        assert link.startswith(f"{url}login?code=") and over[0].rstrip().endswith("for 120 s")
        status, listing = await fetch(url + "api/sessions")
        assert status == 200 and [s["live"] for s in listing["sessions"]] == [False], f"finished? {listing}"
        # The folder is read again once the run is over: its failed try's film shows.
        videos: list[dict] = []
        deadline = time.monotonic() + 30
        while not any(v["url"].endswith("/videos/try-1.mp4") for v in videos):
            assert time.monotonic() < deadline, f"no film of try 1 in the view: {videos}; stderr: {''.join(lines)}"
            await anyio.sleep(0.2)
            videos = (await fetch(url + "api/sessions/current"))[1]["status"]["videos"]
        refused = await anyio.to_thread.run_sync(lambda: note(url, "too late?"))
        assert refused.returncode == 2, refused.stderr
        assert "this session has finished: it can be watched, not steered" in refused.stderr
        process.send_signal(signal.SIGINT)  # Ctrl-C ends the linger: the run's own exit status
        assert process.wait(timeout=30) == 1, "".join(lines)
        assert process.stdout is not None and json.loads(process.stdout.read())["success"] is False
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=30)


def _crafted(folder: Path, records: list[dict], meta: str = '{"benchmark": "fake", "task": "pick-place"}') -> Path:
    """A session folder written by hand (as someone could hand one over), not by faea."""
    folder.mkdir(parents=True)
    (folder / "meta.json").write_text(meta)
    (folder / "tool_calls.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return folder


RESET = {"action": {"max_episode_steps": 10, "control_hz": 20}, "cameras": ["top"], "state": {"hand_pos": [0, 0, 0]}}


@pytest.mark.parametrize(
    "records, meta",
    [
        ([{"tool": "reset", "result": json.dumps(RESET), "duration_ms": "slow"}], None),
        ([{"tool": "reset", "result": json.dumps({**RESET, "action": None})}], None),
        ([{"tool": "reset", "result": json.dumps({k: v for k, v in RESET.items() if k != "action"})}], None),
        ([{"tool": "reset", "result": json.dumps({**RESET, "state": [1, 2]})}], None),
        ([{"tool": "reset", "result": json.dumps(RESET)}], "[" * 100_000 + "]" * 100_000),
        ([{"tool": "reset", "result": json.dumps(RESET)}], '["not", "an", "object"]'),
    ],
    ids=["duration-not-a-number", "action-not-an-object", "action-missing", "state-a-list", "deep-json", "meta-a-list"],
)
def test_faea_view_refuses_a_malformed_folder_in_one_line(tmp_path: Path, records: list[dict], meta: str | None):
    folder = _crafted(tmp_path / "session", records, *([meta] if meta else []))
    done = subprocess.run(faea_command("view", str(folder)), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert len(done.stderr.strip().splitlines()) == 1 and str(folder) in done.stderr


def test_a_crafted_folders_camera_names_are_text_only(tmp_path: Path):
    from faea.launcher.view_folder import FolderView

    reset = {**RESET, "cameras": [1, {"x": 2}, "top"]}
    view = FolderView(_crafted(tmp_path / "session", [{"tool": "reset", "result": json.dumps(reset)}]))
    (live,) = view.sessions.values()
    assert live.snapshot()["status"]["cameras"] == ["top"] and live.camera == "top"


async def test_a_finished_folders_files_are_only_its_recordings_and_run_in_a_sandbox(tmp_path: Path):
    import urllib.request

    from tests.server.live.viewing import operator

    folder = await _recorded_session(tmp_path / "out")
    (folder / "report").mkdir()
    (folder / "report" / "report.html").write_text("<script>fetch('/api/sessions')</script>")
    process, url = _serve_folder(folder)
    try:
        _, listing = await fetch(url + "api/sessions")
        sid = listing["sessions"][0]["id"]
        video = json.loads((folder / "meta.json").read_text())["videos"][0]
        request_ = urllib.request.Request(f"{url}files/{sid}/{video}", headers=operator(url))
        with urllib.request.urlopen(request_, timeout=30) as answer:
            assert answer.headers["content-security-policy"] == "sandbox"
            assert answer.headers["x-content-type-options"] == "nosniff"
        for path in (f"files/{sid}/{video}%00.mp4", f"files/{sid}/videos/%00", "files/_batch/report/report.html"):
            status, answer = await fetch(url + path)
            assert status == 404, (path, status, answer)
    finally:
        process.terminate()
        process.wait(timeout=30)
