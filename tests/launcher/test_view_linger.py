"""The page of a run's live view, opened during the run, goes on after it by itself (the real server
over stdio, the real hand-over, headless Chromium): still logged in, it says "finished" and shows the
end of the last try; a note is refused in words; when the page's server is gone, it says so without a
script error."""

from __future__ import annotations

import socket
import threading
from pathlib import Path

import anyio
import pytest
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from faea.agent_config import serve_args
from faea.launcher.view_linger import LingeringView
from tests.cli.test_view_commands import CONTRAST
from tests.conftest import call_ok
from tests.server.live.test_page import Page, browser
from tests.server.live.viewing import browser_link, fetch

pytestmark = pytest.mark.anyio


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


async def test_an_open_page_follows_the_run_into_its_folder(tmp_path: Path):
    port, folder = _free_port(), tmp_path / "run"
    url = f"http://127.0.0.1:{port}/"
    keeper = LingeringView(port, folder, seconds=120)  # as `faea run --view` starts it, beside the run
    command, *args = serve_args("fake", "pick-place", session_dir=folder, view_port=port, agent="test")
    driver = await anyio.to_thread.run_sync(browser)
    page = Page(driver)
    pill = "document.getElementById('live-pill').textContent"
    lingering = None
    try:
        async with Client(StdioServerParameters(command=command, args=args)) as client:
            state = (await call_ok(client, "reset", seed=2))["state"]
            await page.run(lambda: driver.get(browser_link(url)))  # the run's own view: a login, a cookie
            assert await page.until(f"{pill} === 'live'")
            await call_ok(client, "step", target=[state["cube_pos"][0], 0.0, 0.2], gripper=-1, max_steps=15)
        lingering = threading.Thread(target=keeper.linger, args=(1,), daemon=True)  # the run is over
        lingering.start()
        assert await page.until(f"{pill} === 'finished'", 60), "the open page follows, still logged in"
        assert await page.until(CONTRAST.strip().replace("\n", " ").join(["(() => {", "})()"]), 60) > 30
        assert await page.value("document.getElementById('frame-note').textContent") == (
            "by deterministic replay of try 1 (the end of try 1)"
        )
        status, answer = await fetch(url + "api/sessions/current/note", {"text": "too late?"})
        assert status == 400 and "this session has finished: it can be watched, not steered" in answer["error"]
        keeper.stop()
        assert await page.until(f"{pill}.startsWith('connection lost')")
        errors = [e["message"] for e in await page.run(lambda: driver.get_log("browser")) if "Uncaught" in e["message"]]
        assert not errors, errors
    finally:
        keeper.stop()
        await anyio.to_thread.run_sync(driver.quit)
