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
from tests.conftest import call_ok, connect, session_dir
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


async def test_a_run_that_ends_while_its_folder_is_read_is_read_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """The hand-over reads the folder when it takes the port; a run that ends during that read must not
    leave the page without what the run wrote last (its films): the folder is read once more."""
    from faea.launcher import view_folder

    async with connect(tmp_path / "runs") as client:
        await call_ok(client, "reset", seed=0)
    folder = session_dir(tmp_path / "runs")

    class Keeper(LingeringView):
        async def _main(self) -> None:  # the test serves, not the hand-over's own wait for the port
            return None

    keeper = Keeper(_free_port(), folder, seconds=120)
    reads: list[Path] = []

    class EndsDuringTheFirstRead(view_folder.FolderView):
        def __init__(self, path: Path) -> None:
            super().__init__(path)
            reads.append(path)
            keeper._over.set()  # the run ended while the folder was being read

    monkeypatch.setattr(view_folder, "FolderView", EndsDuringTheFirstRead)
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", keeper.port))
        listener.listen()
        async with anyio.create_task_group() as tasks:
            tasks.start_soon(keeper._serve, listener)
            with anyio.fail_after(10):
                while len(reads) < 2:
                    await anyio.sleep(0.05)
            keeper._stop.set()
    assert reads == [folder, folder]
