"""Perturbed observations through a real MCP client (the fake simulator in a real worker).

Each perturbation changes what reset, get_obs and step return, with the statistics it promises
over many seeded samples, and reproducibly; success, the saved episode and replay never see it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from faea.adapters.fake import FakeBenchmark
from faea.contract.rotations import angle_between, rpy_to_matrix
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.server.session.perturb import PROFILES, Perturbation, PerturbationError, parse_grid, parse_perturbation
from tests.conftest import call_ok, connect, session_dir

pytestmark = pytest.mark.anyio
SAMPLES = 400


def true_state(seed: int = 0) -> dict:
    adapter = FakeBenchmark().make("pick-place")
    adapter.reset(seed)
    return adapter.state()


async def observations(client, count: int = SAMPLES) -> list[dict]:
    return [await call_ok(client, "get_obs") for _ in range(count)]


async def test_position_noise_has_the_promised_spread_and_no_mean(tmp_path: Path):
    truth = np.array(true_state()["cube_pos"])
    async with connect(tmp_path, perturbation=Perturbation(noise=0.01)) as client:
        opening = await call_ok(client, "reset")
        seen = await observations(client)
    errors = np.array([o["cube_pos"] for o in seen]) - truth
    assert opening["state"]["cube_pos"] != truth.tolist(), "the reset's state is perturbed too"
    assert np.all(np.abs(errors.mean(axis=0)) < 4 * 0.01 / np.sqrt(SAMPLES))
    assert np.allclose(errors.std(axis=0), 0.01, rtol=0.12), errors.std(axis=0)
    assert all(o["hand_pos"] == seen[0]["hand_pos"] and o["goal_pos"] == true_state()["goal_pos"] for o in seen), (
        "proprioception and the structured goal are exact"
    )


async def test_rotation_noise_yaw_only_and_isotropic(tmp_path: Path):
    truth = true_state()["cube_rpy"]
    async with connect(tmp_path / "yaw", perturbation=Perturbation(yaw=5.0)) as client:
        await call_ok(client, "reset")
        yawed = [o["cube_rpy"] for o in await observations(client)]
    offsets = (np.array([r[2] for r in yawed]) - truth[2] + 180) % 360 - 180
    assert abs(offsets.mean()) < 4 * 5.0 / np.sqrt(SAMPLES) and np.isclose(offsets.std(), 5.0, rtol=0.12)
    assert all(r[:2] == truth[:2] for r in yawed), "yaw noise turns about the vertical only"
    async with connect(tmp_path / "rot", perturbation=Perturbation(rot=3.0)) as client:
        await call_ok(client, "reset")
        turned = [o["cube_rpy"] for o in await observations(client)]
    angles = np.array([angle_between(rpy_to_matrix(truth), rpy_to_matrix(r)) for r in turned])
    # The angle of a rotation vector with N(0, σ²) per axis is Maxwell distributed: mean σ·√(8/π).
    assert np.isclose(angles.mean(), 3.0 * np.sqrt(8 / np.pi), rtol=0.1), angles.mean()
    assert np.std([r[0] for r in turned]) > 1.0, "isotropic: roll moves too"


async def test_bias_is_one_offset_of_the_given_length_per_try(tmp_path: Path):
    truth = np.array(true_state()["cube_pos"])
    async with connect(tmp_path, perturbation=Perturbation(bias=0.02, noise=0.002)) as client:
        offsets = []
        for _ in range(3):
            await call_ok(client, "reset")
            offsets.append(np.mean([o["cube_pos"] for o in await observations(client, 100)], axis=0) - truth)
    for offset in offsets:
        assert np.linalg.norm(offset) == pytest.approx(0.02, abs=0.0015)
    assert np.linalg.norm(offsets[0] - offsets[1]) > 0.005, "each try draws its own bias"


async def test_latency_shows_objects_as_they_were_k_steps_ago(tmp_path: Path):
    async with connect(tmp_path, perturbation=Perturbation(latency=3)) as client:
        state = (await call_ok(client, "reset"))["state"]
        cube = state["cube_pos"]
        await call_ok(client, "step", target=cube, gripper=-1, max_steps=100, tolerance=0.001)
        await call_ok(client, "step", target=cube, gripper=1, max_steps=5)  # held: the cube moves with the hand
        hands, cubes = [], []
        for i in range(10):
            result = await call_ok(client, "step", target=[cube[0] + 0.1, cube[1], 0.2], gripper=1)
            hands.append(result["state"]["hand_pos"])
            cubes.append(result["state"]["cube_pos"])
            if i == 9:
                observed = await call_ok(client, "get_obs")
    for k in range(3, 10):
        assert cubes[k] == hands[k - 3], f"step {k}: the cube is seen where the (exact) hand was 3 steps before"
    assert observed["cube_pos"] == cubes[9] and observed["hand_pos"] == hands[9]


async def test_missed_detections_drop_whole_objects_at_the_given_rate(tmp_path: Path):
    async with connect(tmp_path, perturbation=Perturbation(drop=0.25)) as client:
        await call_ok(client, "reset")
        seen = await observations(client)
    missing = [o for o in seen if "cube_pos" not in o]
    rate = len(missing) / SAMPLES
    assert abs(rate - 0.25) < 3 * np.sqrt(0.25 * 0.75 / SAMPLES), rate
    assert all("cube_rpy" not in o for o in missing), "an object goes missing whole"
    assert all("hand_pos" in o and "goal_pos" in o for o in seen)


async def test_the_same_seed_gives_the_same_observations(tmp_path: Path):
    spec = PROFILES["medium"]

    async def sample(folder: Path, seed: int | None) -> list[dict]:
        async with connect(folder, perturbation=Perturbation(**{**spec.describe(), "seed": seed})) as client:
            states = [(await call_ok(client, "reset"))["state"]]
            states += [await call_ok(client, "get_obs") for _ in range(20)]
            states.append((await call_ok(client, "step", target=[0.1, 0.1, 0.1], gripper=-1, max_steps=15))["state"])
            return states

    first, again, other = (
        await sample(tmp_path / "a", 7),
        await sample(tmp_path / "b", 7),
        await sample(tmp_path / "c", 8),
    )
    assert first == again and first != other
    meta = json.loads((session_dir(tmp_path / "a") / "meta.json").read_text())
    assert meta["perturbation"] == {**spec.describe(), "seed": 7}


async def test_success_episode_and_replay_ignore_the_perturbation(tmp_path: Path):
    truth = true_state(4)
    cube, goal = truth["cube_pos"], truth["goal_pos"]
    plan = {
        "target": [cube[0], cube[1], 0.1],
        "gripper": -1,
        "max_steps": 60,
        "tolerance": 0.003,
        "waypoints": [
            {"target": cube, "gripper": -1, "max_steps": 60, "tolerance": 0.002},
            {"target": cube, "gripper": 1, "max_steps": 2},
            {"target": goal, "gripper": 1, "max_steps": 60, "tolerance": 0.002},
        ],
    }
    digests = []
    for name, spec in (("clean", None), ("perturbed", PROFILES["high"])):
        async with connect(tmp_path / name, perturbation=spec) as client:
            await call_ok(client, "reset", seed=4)
            result = await call_ok(client, "step", **plan)
            verdict = await call_ok(client, "check_success")
        assert result["success"] and verdict["success"], name
        folder = session_dir(tmp_path / name)
        episode = load_episode(folder / "episode.json")
        digests.append(episode["actions_digest"])
        assert (await replay(episode))["success"], f"{name}: the episode replays"
    assert digests[0] == digests[1], "the recorded actions are the commanded targets, whatever was observed"
    assert episode["perturbation"] == {**PROFILES["high"].describe(), "seed": 0, "try": 1}
    assert json.loads((folder / "meta.json").read_text())["success"]


async def test_tool_descriptions_say_when_observations_are_noisy(tmp_path: Path):
    async with connect(tmp_path / "a", perturbation=Perturbation(noise=0.01)) as client:
        noisy = {t.name: t.description for t in (await client.list_tools()).tools}
    async with connect(tmp_path / "b") as client:
        exact = {t.name: t.description for t in (await client.list_tools()).tools}
    for tool in ("reset", "get_obs", "step"):
        assert "may be noisy" in noisy[tool] and "may be noisy" not in exact[tool]
    assert "may be noisy" not in noisy["check_success"]


def test_profiles_flags_and_grids_parse():
    assert parse_perturbation("medium,drop=0.2") == Perturbation(**{**PROFILES["medium"].describe(), "drop": 0.2})
    assert parse_perturbation("noise=0.01,yaw=5,bias=0.02,latency=2,drop=0.1").label() == (
        "noise=0.01,yaw=5,bias=0.02,latency=2,drop=0.1"
    )
    assert [p.noise for p in parse_grid("noise=0/0.005/0.01,latency=2")] == [0, 0.005, 0.01]
    assert len(parse_grid("noise=0/0.01,drop=0/0.1")) == 4
    for bad, why in (("noise=-1", ">= 0"), ("wobble=2", "neither a profile"), ("drop=2", "probability")):
        with pytest.raises(PerturbationError, match=why):
            parse_perturbation(bad)
    with pytest.raises(PerturbationError, match="grid"):
        parse_perturbation("noise=0/0.01")
