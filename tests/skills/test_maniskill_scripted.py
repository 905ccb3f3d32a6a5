"""The scripted agent solves ManiSkill3 tasks through the MCP tools alone; its successes replay."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from faea.adapters.registry import BenchmarkUnavailableError
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.skills.agent import solve
from tests.conftest import import_or_skip, session_dir, skip_unless_installed
from tests.server.video_probe import probe

import_or_skip("mani_skill", "ManiSkill is an extra: pip install faea[maniskill]")

pytestmark = pytest.mark.anyio


@pytest.fixture(scope="module", autouse=True)
def vulkan_device() -> None:
    from faea.adapters.maniskill import vulkan_device_summary

    try:
        vulkan_device_summary()
    except BenchmarkUnavailableError as exc:  # the adapter tests cover this message
        skip_unless_installed(str(exc))


async def test_scripted_agent_solves_pick_cube_through_the_tools(client_factory, tmp_path: Path):
    async with client_factory(benchmark="maniskill", task="PickCube-v1") as client:
        report = await solve(client, "maniskill", "PickCube-v1", video=True)
    assert report["success"] and report["tries"] == 1, report
    assert report["tool_calls"] <= 10  # reset, record x2, a handful of steps, check_success
    folder = session_dir(tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["success"] and meta["steps"] == report["steps"] <= 50  # ManiSkill's episode limit
    assert probe(folder / meta["videos"][0])["codec"] == "h264"
    assert (await replay(load_episode(folder / "episode.json")))["success"]


@pytest.mark.parametrize("task", ["PushCube-v1", "StackCube-v1"])
async def test_scripted_agent_solves_push_and_stack(client_factory, task: str):
    async with client_factory(benchmark="maniskill", task=task, seed=1) as client:
        report = await solve(client, "maniskill", task, video=False)
    assert report["success"] and report["tries"] == 1, report
