"""Every try is kept as an episode (``episodes/try-N.json``) and `faea replay --try N` re-runs it.

A failed try replays to the same final state on every simulator (the digest of its whole state);
an edited one does not, and says why; a server killed mid-try leaves its try up to the last call;
folders written before every try was kept (successful tries only, format 2) still replay.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from mcp.client import Client

from faea.server.mcp.server import build_server
from faea.server.replay import replay
from faea.server.session.episode import TRY_FORMAT, EpisodeFormatError, actions_digest, load_episode, validate_episode
from faea.server.session.session import ServerConfig
from faea.server.worker.pool import WorkerPool
from tests.conftest import call_ok, faea_command, import_or_skip, require_maniskill, session_dir

pytestmark = pytest.mark.anyio


def replay_try(folder: Path, index: int) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        faea_command("replay", str(folder), "--try", str(index)), capture_output=True, text=True, timeout=180
    )


async def _fail_then_solve(client: Client) -> None:
    """Try 1 reaches for nothing and is reset; try 2 solves the fake pick-place and goes on stepping."""
    state = (await call_ok(client, "reset", seed=4))["state"]
    await call_ok(client, "step", target=[0.0, 0.0, 0.3], gripper=-1, max_steps=20)
    await call_ok(client, "step", target=[0.05, 0.05, 0.2], gripper=1, max_steps=10)
    state = (await call_ok(client, "reset", seed=4))["state"]
    await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=100, tolerance=0.001)
    await call_ok(client, "step", target=state["cube_pos"], gripper=1, max_steps=2)
    assert (await call_ok(client, "step", target=state["goal_pos"], gripper=1, max_steps=100))["success"]
    await call_ok(client, "step", target=state["goal_pos"], gripper=-1, max_steps=5)  # past the success


async def test_every_try_is_an_episode_and_each_replays_to_its_final_state(client_factory, tmp_path: Path):
    async with client_factory() as client:
        await _fail_then_solve(client)
    folder = session_dir(tmp_path)
    failed, solved = load_episode(folder, 1), load_episode(folder, 2)
    assert failed["format"] == solved["format"] == TRY_FORMAT
    assert (failed["outcome"], failed["ended_by"], failed["steps"]) == ("failed", "reset", 30)
    assert failed["success_step"] is None and len(failed["actions"]) == 2
    assert (solved["outcome"], solved["ended_by"]) == ("success", "the session's end")
    latest = load_episode(folder)  # episode.json: the successful try up to its success, as before
    assert solved["success_step"] == latest["steps"] < solved["steps"], "the try's episode keeps the steps after"
    assert solved["actions"][-1]["steps"] == 5
    meta = json.loads((folder / "meta.json").read_text())
    assert [(t["try"], t["outcome"], t["episode"]) for t in meta["tries"]] == [
        (1, "failed", "episodes/try-1.json"),
        (2, "success", "episodes/try-2.json"),
    ]
    for index, episode in ((1, failed), (2, solved)):
        done = replay_try(folder, index)
        report = json.loads(done.stdout)
        assert done.returncode == 0, done.stderr
        assert report["reproduced"] and report["final_state_match"] and report["matches_claim"]
        assert report["state_digest"] == episode["final_state_digest"]
        assert f"try {index} ({episode['outcome']}) reproduces" in done.stderr
    assert (await replay(solved))["success_step"] == latest["steps"]


async def test_an_edited_try_does_not_replay_and_says_why(client_factory, tmp_path: Path):
    async with client_factory() as client:
        await _fail_then_solve(client)
    folder = session_dir(tmp_path)
    path = folder / "episodes" / "try-1.json"
    original = json.loads(path.read_text())

    def edited(change) -> subprocess.CompletedProcess[str]:
        episode = json.loads(json.dumps(original))
        change(episode)
        path.write_text(json.dumps(episode))
        return replay_try(folder, 1)

    def moved_and_resigned(episode: dict) -> None:  # a forger who recomputes the actions' digest
        episode["actions"][1]["target"][1] += 0.05
        episode["actions_digest"] = actions_digest(episode["actions"])

    done = edited(moved_and_resigned)
    report = json.loads(done.stdout)
    assert done.returncode == 1 and not report["reproduced"] and report["final_state_match"] is False
    assert "the replay ended in another state than the try: hand_pos differs by" in done.stderr
    assert "meta.json records for this try" in done.stderr, "meta.json still has the digest of what ran"
    done = edited(lambda e: e.update(final_state_digest="0" * 64))
    assert done.returncode == 1 and "another state than the try" in done.stderr

    async def differences(change) -> list[str]:
        episode = json.loads(json.dumps(original))
        change(episode)
        return (await replay(episode))["differences"]

    assert any(
        "edited after it was written" in d for d in await differences(lambda e: e["actions"][1].update(gripper=-1.0))
    )
    claimed = await differences(lambda e: e.update(outcome="success", success_step=12))
    assert "success never held in the replay; the try succeeded" in claimed
    for change, problem in [
        (lambda e: e["actions"][1].update(steps=9), "'steps' is 30, but the actions hold 29"),
        (lambda e: e.update(outcome="success"), "'outcome' is success exactly when 'success_step' is set"),
        (lambda e: e.update(outcome="won"), "'outcome' must be one of success, failed, spoiled, running"),
        (lambda e: e.update(final_state_digest="abc"), "'final_state_digest' must be a SHA-256 hex digest"),
    ]:
        episode = json.loads(json.dumps(original))
        change(episode)
        assert any(problem in p for p in validate_episode(episode)), (problem, validate_episode(episode))


async def test_a_try_is_on_disk_after_each_of_its_calls(client_factory, tmp_path: Path):
    """What a server killed mid-try leaves: the try up to its last call, which replays."""
    async with client_factory() as client:
        await call_ok(client, "reset", seed=1)
        await call_ok(client, "step", target=[0.1, 0.0, 0.2], gripper=-1, max_steps=15)
        folder = session_dir(tmp_path)
        episode = json.loads((folder / "episodes" / "try-1.json").read_text())
        assert (episode["outcome"], episode["ended_by"], episode["steps"]) == ("running", None, 15)
        assert json.loads((folder / "meta.json").read_text())["tries"][0]["outcome"] == "running"
        snapshot = tmp_path / "snapshot"
        shutil.copytree(folder, snapshot)  # the folder as SIGKILL would leave it now
        await call_ok(client, "step", target=[0.0, 0.1, 0.2], gripper=-1, max_steps=5)
    done = replay_try(snapshot, 1)
    assert done.returncode == 0 and json.loads(done.stdout)["steps"] == 15, done.stderr
    assert load_episode(folder, 1)["steps"] == 20


def test_a_folder_from_before_every_try_was_kept_still_replays(tmp_path: Path):
    episode = {
        "format": "faea.episode/2",
        "benchmark": "fake",
        "task": "reach",
        "seed": 2,
        "try": 1,
        "steps": None,
        "max_episode_steps": 400,
        "actions": [{"target": [0.0, 0.0, 0.1], "gripper": -1.0, "steps": 5}],
    }
    (tmp_path / "episodes").mkdir()
    (tmp_path / "episodes" / "try-1.json").write_text(json.dumps(episode))
    assert validate_episode(episode) == []
    done = replay_try(tmp_path, 1)
    assert done.returncode == 1 and json.loads(done.stdout)["success"] is False  # as before: no success, exit 1
    for where, wanted, says in [
        (tmp_path, 2, "no episode of try 2; tries with an episode: 1"),
        (tmp_path, None, "replay one with --try N (tries: 1)"),
        (tmp_path / "episodes" / "try-1.json", 1, "--try takes a session or run folder"),
    ]:
        with pytest.raises(EpisodeFormatError, match=re.escape(says)):
            load_episode(where, wanted)


BENCHMARKS = {
    "metaworld": ("pick-place-v3", lambda: import_or_skip("metaworld", "MetaWorld is not installed")),
    "libero": ("libero_object/0", lambda: import_or_skip("libero", "LIBERO is not installed")),
    "robosuite": ("Lift", lambda: import_or_skip("robosuite", "robosuite is not installed")),
    "maniskill": ("PickCube-v1", require_maniskill),
}


@pytest.mark.parametrize("benchmark", list(BENCHMARKS))
async def test_a_failed_try_replays_to_the_same_final_state(benchmark: str, tmp_path: Path):
    """On each real simulator: a short failed try (two moves, the second cut by a 30-step episode limit)
    replays in another simulator to the same digest of the whole simulator state, and an edited one
    does not. The session and the replay share a warm worker, reset to a state proven equal to a new
    one's (tests/server/test_pool.py), as a batch's verification does: one simulator built, not two."""
    task, check = BENCHMARKS[benchmark]
    check()
    pool = WorkerPool(1)
    config = ServerConfig(benchmark=benchmark, task=task, out_root=tmp_path, max_episode_steps=30)
    try:
        async with Client(build_server(config, workers=pool)) as client:
            hand = (await call_ok(client, "reset", seed=1))["state"]["hand_pos"]
            await call_ok(client, "step", target=[hand[0] + 0.05, hand[1], hand[2] - 0.05], gripper=-1, max_steps=15)
            cut = await call_ok(
                client, "step", target=[hand[0], hand[1] + 0.05, hand[2] - 0.1], gripper=1, max_steps=50
            )
            assert cut["steps_left"] == 0 and not cut["success"]
        episode = load_episode(session_dir(tmp_path), 1)
        assert (episode["outcome"], episode["steps"]) == ("failed", 30)
        report = await replay(episode, workers=pool)
        assert report["reproduced"] and report["final_state_match"], report["differences"]
        episode["actions"][1]["target"][2] += 0.03
        episode["actions_digest"] = actions_digest(episode["actions"])
        report = await replay(episode, workers=pool)
        assert not report["reproduced"] and report["final_state_match"] is False
        assert any("hand_pos differs by" in d for d in report["state_differences"]), report["state_differences"]
    finally:
        await pool.close()


def test_a_tries_actions_encoded_as_they_come_are_the_same_bytes_and_digest_as_encoded_whole(tmp_path: Path):
    # The episode is rewritten after every call from actions encoded once each (`EncodedActions`); the
    # file and its digest must be exactly those of encoding the whole list again.
    import numpy as np

    from faea.server.atomic import write_text
    from faea.server.files import write_json
    from faea.server.session.try_file import EncodedActions, episode_text

    actions: list[dict] = []
    encoded = EncodedActions()
    calls = [
        [{"target": [0.1, np.float64(0.2), 0.3], "gripper": -1.0, "steps": 12}],
        [{"target": [0.0, 0.0, 0.1], "gripper": 1.0, "orientation": [180.0, 0.0, 90.0], "steps": 3, "cancelled": True}],
        [
            {"target": [1e-9, -0.0, 2.5], "gripper": 0.5, "steps": 1},
            {"target": [0.3, 0.2, 0.1], "gripper": 1, "steps": 7},
        ],
    ]
    for call in calls:
        actions.extend(call)
        encoded.extend(actions)
        episode = {"format": TRY_FORMAT, "try": 1, "note": '"actions": "x"', "actions": actions, "after": [1, 2]}
        write_json(tmp_path / "whole.json", episode, indent=None)
        write_text(tmp_path / "encoded.json", episode_text(episode, encoded))
        assert (tmp_path / "encoded.json").read_bytes() == (tmp_path / "whole.json").read_bytes()
        assert encoded.digest == actions_digest(json.loads((tmp_path / "whole.json").read_text())["actions"])
