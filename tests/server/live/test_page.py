"""The live view's page in a real browser (Debian's headless Chromium, driven by chromedriver through
selenium): it loads, its frame changes after a step, its timeline grows with each call, a note typed
into its box reaches the agent's next tool result once, and pause holds the next call."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import anyio
import pytest

from tests.conftest import call_ok, import_or_skip, session_dir, skip_unless_installed
from tests.server.live.viewing import browser_link, held_until_resumed, viewed

pytestmark = pytest.mark.anyio
import_or_skip("selenium", "the live view's browser tests drive Chromium with selenium (pip install -e '.[dev]')")


def browser() -> Any:
    """Headless Chromium (Debian's `chromium` and `chromium-driver`), as a person's browser would load the page."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium is None or driver is None:
        skip_unless_installed("the browser tests need apt-get install chromium chromium-driver (make install does)")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1400,1100",
    ):
        options.add_argument(flag)
    return webdriver.Chrome(options=options, service=Service(driver))


class Page:
    """The page in the browser; every browser call runs in a thread, so the server keeps serving."""

    def __init__(self, driver: Any) -> None:
        self.driver = driver

    async def run(self, fn: Any) -> Any:
        return await anyio.to_thread.run_sync(fn)

    async def value(self, script: str) -> Any:
        return await self.run(lambda: self.driver.execute_script(f"return {script};"))

    async def until(self, script: str, timeout: float = 30.0) -> Any:
        """Wait until the page's `script` is truthy; its value."""
        with anyio.fail_after(timeout):
            while not (value := await self.value(script)):
                await anyio.sleep(0.1)
        return value

    async def click(self, element_id: str) -> None:
        await self.run(lambda: self.driver.find_element("id", element_id).click())

    async def type(self, element_id: str, text: str) -> None:
        await self.run(lambda: self.driver.find_element("id", element_id).send_keys(text))


ROWS = "document.querySelectorAll('#timeline tr').length"
FRAME_SEQ = "Number(document.getElementById('frame').dataset.seq || 0)"


async def test_the_page_follows_the_session_and_steers_it(tmp_path: Path):
    driver = await anyio.to_thread.run_sync(browser)
    page = Page(driver)
    try:
        async with viewed(tmp_path) as (client, url, _):
            state = (await call_ok(client, "reset"))["state"]
            await page.run(lambda: driver.get(browser_link(url)))  # the login link, traded for the cookie
            assert await page.until(f"{ROWS} === 1"), "the reset is on the timeline"
            assert await page.until("document.getElementById('instruction').textContent.includes('cube')")
            first = await page.until(FRAME_SEQ)
            await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=40)
            assert await page.until(f"{ROWS} === 2"), "the step is on the timeline"
            assert await page.until(f"{FRAME_SEQ} > {first}"), "the frame changed after the step"
            assert await page.until("document.getElementById('t').textContent === '40'")

            await page.type("note-text", "close the gripper before lifting")
            await page.click("note-send")
            assert await page.until("document.getElementById('notes-pending').textContent === '1'")
            assert (await call_ok(client, "get_obs"))["operator_notes"] == ["close the gripper before lifting"]
            assert "operator_notes" not in await call_ok(client, "get_obs"), "the note went out once"
            assert await page.until(f"{ROWS} === 4")

            await page.click("pause")
            assert await page.until("document.getElementById('banner').style.display === 'block'")

            async def banner_says_waiting() -> None:
                assert await page.until("document.getElementById('banner').textContent.includes('waiting')")

            await held_until_resumed(client, "check_success", lambda: page.click("resume"), banner_says_waiting)
            assert await page.until(f"{ROWS} === 5")
        logged = (session_dir(tmp_path) / "tool_calls.jsonl").read_text().splitlines()
        assert sum("operator_notes" in json.loads(line) for line in logged) == 1
    finally:
        await anyio.to_thread.run_sync(driver.quit)
