"""LIBERO and robosuite through a real MCP session: reset, step, success, replay, video."""

from __future__ import annotations

from pathlib import Path

import pytest

from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.skills.agent import solve
from tests.conftest import call_ok, session_dir
from tests.server.video_probe import probe

pytestmark = pytest.mark.anyio


async def test_libero_object_pick_place_through_mcp(client_factory, tmp_path: Path):
    async with client_factory(benchmark="libero", task="libero_object/0") as client:
        opening = await call_ok(client, "reset")
        assert opening["action"]["max_episode_steps"] == 280
        assert "alphabet_soup_1_pos" in opening["state"] and "basket_1_contain_region_pos" in opening["state"]
        first = await call_ok(client, "step", target=opening["state"]["hand_pos"], gripper=-1, max_steps=3)
        assert first["steps"] == 3 and not first["success"]
        report = await solve(client, "libero", "libero_object/0", video=True)
        assert report["success"], report
        assert (await call_ok(client, "check_success"))["success"]
    folder = session_dir(tmp_path)
    video = next((folder / "videos").glob("*.mp4"))
    assert probe(video)["codec"] == "h264"
    episode = load_episode(folder / "episode.json")
    assert episode["benchmark"] == "libero" and (await replay(episode))["success"]


@pytest.mark.parametrize("task", ["Lift", "Stack"])
async def test_robosuite_scripted(client_factory, tmp_path: Path, task: str):
    async with client_factory(benchmark="robosuite", task=task) as client:
        report = await solve(client, "robosuite", task, video=False)
    assert report["success"] and report["tries"] == 1, report
    assert (await replay(load_episode(session_dir(tmp_path) / "episode.json")))["success"]
