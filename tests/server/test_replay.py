"""`faea replay` re-runs an episode in a fresh simulator and tells whether success reproduces."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from faea.server.replay import replay
from faea.server.session.episode import EpisodeFormatError, load_episode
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


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (lambda e: e.update(actions="many"), "'actions' must be a list"),
        (lambda e: e.update(benchmark="nosuch"), "unknown benchmark 'nosuch'"),
        (lambda e: e.update(task="--help"), "unknown task '--help'"),
        (lambda e: e["actions"][0].update(gripper=7), "gripper must be a number in [-1, 1]"),
        (lambda e: e["actions"][0].update(target=[0, 0]), "target must be 3 finite numbers"),
        (lambda e: e.update(max_episode_steps=10**9), "'max_episode_steps' must be an integer"),
        (lambda e: e["actions"][0].update(steps=401), "more than the episode limit of 400"),
        (lambda e: e.update(actions=[{"target": [0, 0, 0.1], "gripper": 0, "steps": 0}] * 100_001), "more than 100000"),
    ],
    ids=["actions", "benchmark", "task", "gripper", "target", "limit", "over-limit", "too-many-actions"],
)
def test_malformed_and_oversized_episodes_exit_2_with_the_reason(tmp_path: Path, change, reason: str):
    episode = {
        "format": "faea.episode/2",
        "benchmark": "fake",
        "task": "pick-place",
        "seed": 0,
        "max_episode_steps": 400,
        "actions": [{"target": [0, 0, 0.1], "gripper": 0, "steps": 5}],
    }
    change(episode)
    path = tmp_path / "episode.json"
    path.write_text(json.dumps(episode))
    done = subprocess.run(faea_command("replay", str(path)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and reason in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert done.stdout == ""


def test_a_huge_file_is_refused_before_it_is_read(tmp_path: Path):
    path = tmp_path / "episode.json"
    with open(path, "wb") as f:
        f.truncate((64 << 20) + 1)
    done = subprocess.run(faea_command("replay", str(path)), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "more than an episode can be" in done.stderr


async def test_replay_of_a_run_folder_checks_the_claimed_digest(client_factory, tmp_path: Path):
    async with client_factory() as client:
        await _solve_fake(client)
    folder = session_dir(tmp_path)
    done = subprocess.run(faea_command("replay", str(folder)), capture_output=True, text=True, timeout=120)
    report = json.loads(done.stdout)
    assert done.returncode == 0 and report["success"] and report["matches_claim"] is True
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["episode_digest"] == report["actions_digest"]
    episode = json.loads((folder / "episode.json").read_text())
    episode["actions"][-1]["target"][0] += 0.001  # still succeeds, but it is not the episode meta.json vouches for
    (folder / "episode.json").write_text(json.dumps(episode))
    done = subprocess.run(faea_command("replay", str(folder)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and json.loads(done.stdout)["matches_claim"] is False
    assert "differ from the ones meta.json claims" in done.stderr


async def test_a_switched_task_is_recorded_and_replays(tmp_path: Path):
    """`faea serve --allow-task-switch` over stdio: the episode is the task switched to, and replays."""
    from mcp.client import Client

    from faea.agent_config import serve_args
    from faea.launcher.scripted import server_parameters

    session = tmp_path / "session"
    argv = serve_args("fake", "pick-place", session_dir=session, allow_task_switch=True, agent="test")
    async with Client(server_parameters(argv)) as client:
        opening = await call_ok(client, "reset", task="reach", seed=2)
        assert opening["task"] == "reach" and "cube_pos" not in opening["state"]
        goal = opening["state"]["goal_pos"]
        assert (await call_ok(client, "step", target=goal, gripper=-1, max_steps=100, tolerance=0.002))["success"]
        assert (await call_ok(client, "check_success"))["success"]
    episode = load_episode(session / "episode.json")
    assert (episode["task"], episode["seed"]) == ("reach", 2)
    assert json.loads((session / "meta.json").read_text())["task"] == "reach"
    # The same actions on the server's first task would not succeed: the replay must run "reach".
    done = subprocess.run(faea_command("replay", str(session)), capture_output=True, text=True, timeout=120)
    report = json.loads(done.stdout)
    assert done.returncode == 0 and report["success"] and report["matches_claim"] is True, done.stderr
    assert not (await replay({**episode, "task": "pick-place"}))["success"]


async def test_a_session_that_succeeds_twice_vouches_for_its_latest_episode(client_factory, tmp_path: Path):
    # episode.json holds the latest successful try; meta.json's digest must be that one's, or the
    # replay (and `faea run`'s verification, and `faea export`) would call an honest session tampered.
    async with client_factory(task="reach") as client:
        for seed in (1, 2):
            goal = (await call_ok(client, "reset", seed=seed))["state"]["goal_pos"]
            assert (await call_ok(client, "step", target=goal, gripper=-1, max_steps=100, tolerance=0.002))["success"]
    folder = session_dir(tmp_path)
    meta, episode = (json.loads((folder / name).read_text()) for name in ("meta.json", "episode.json"))
    assert meta["tries_to_success"] == 1 and episode["try"] == 2
    assert meta["episode_digest"] == episode["actions_digest"]
    done = subprocess.run(faea_command("replay", str(folder)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and json.loads(done.stdout)["matches_claim"] is True, done.stdout + done.stderr
