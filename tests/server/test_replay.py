"""`faea replay` re-runs an episode in a fresh simulator and tells whether success reproduces."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from faea.server.episode import EpisodeFormatError, load_episode
from faea.server.replay import replay
from tests.conftest import call_ok, faea_command, session_dir

pytestmark = pytest.mark.anyio


async def _solve_fake(client) -> None:
    state = (await call_ok(client, "reset", seed=4))["state"]
    await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=100, tolerance=0.001)
    await call_ok(client, "step", target=state["cube_pos"], gripper=1, max_steps=2)
    result = await call_ok(client, "step", target=state["goal_pos"], gripper=1, max_steps=100)
    assert result["success"]


async def test_replay_reproduces_success(client_factory, tmp_path: Path):
    async with client_factory() as client:
        await _solve_fake(client)
    path = session_dir(tmp_path) / "episode.json"
    episode = load_episode(path)
    report = await replay(episode)
    assert report["success"] and report["success_step"] == episode["steps"] and episode["seed"] == 4
    done = subprocess.run(faea_command("replay", str(path)), capture_output=True, text=True)
    assert done.returncode == 0 and json.loads(done.stdout)["success"]


async def test_replay_catches_a_tampered_episode(client_factory, tmp_path: Path):
    async with client_factory() as client:
        await _solve_fake(client)
    path = session_dir(tmp_path) / "episode.json"
    episode = json.loads(path.read_text())
    episode["seed"] = 5  # another scene: the same actions no longer place the cube
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(episode))
    done = subprocess.run(faea_command("replay", str(tampered)), capture_output=True, text=True)
    assert done.returncode == 1 and json.loads(done.stdout)["success"] is False


def test_replay_refuses_what_is_not_an_episode(tmp_path: Path):
    (tmp_path / "x.json").write_text('{"hello": 1}')
    with pytest.raises(EpisodeFormatError, match="not a valid faea episode"):
        load_episode(tmp_path / "x.json")
    done = subprocess.run(faea_command("replay", str(tmp_path / "missing.json")), capture_output=True, text=True)
    assert done.returncode == 2 and "no such file" in done.stderr
