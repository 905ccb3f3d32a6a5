"""The scripted agent solves tasks through the tools alone; its successes replay."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from faea.launcher.scripted import solve_over_stdio
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.skills.agent import solve
from tests.conftest import session_dir
from tests.server.video_probe import probe

pytestmark = pytest.mark.anyio


async def test_demo_path_solves_pick_place_over_stdio(tmp_path: Path):
    report = await solve_over_stdio("metaworld", "pick-place-v3", out=tmp_path)
    assert report["success"] and report["tries"] == 1
    folder = Path(report["output_dir"])
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["success"] and meta["agent"] == "scripted" and meta["steps"] == report["steps"]
    calls = (folder / "tool_calls.jsonl").read_text().splitlines()
    assert len(calls) == report["tool_calls"] == meta["tool_calls"]
    assert probe(folder / meta["videos"][0])["codec"] == "h264"
    assert (await replay(load_episode(folder / "episode.json")))["success"]


@pytest.mark.parametrize("task", ["drawer-open-v3", "door-open-v3", "basketball-v3"])
async def test_metaworld_expert_translation(client_factory, tmp_path: Path, task: str):
    async with client_factory(benchmark="metaworld", task=task) as client:
        report = await solve(client, "metaworld", task, video=False)
    assert report["success"], report
    assert (await replay(load_episode(session_dir(tmp_path) / "episode.json")))["success"]


async def test_fake_pick_place(client_factory):
    async with client_factory() as client:
        report = await solve(client, "fake", "pick-place", video=False)
    assert report["success"] and report["tries"] == 1 and report["tool_calls"] < 12
