"""Tool contract v2 through a real MCP client: orientation, settled resets, stalls, waypoints, episode limits."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from faea.server.replay import replay
from faea.server.session.episode import load_episode
from tests.conftest import call_error, call_ok, import_or_skip, session_dir

pytestmark = pytest.mark.anyio


def _simulator_available(benchmark: str) -> None:
    if benchmark in ("libero", "robosuite"):
        import_or_skip("robosuite", "robosuite and LIBERO (faea[libero]) are not installed")
    if benchmark == "maniskill":
        from tests.adapters.test_maniskill import require_maniskill

        require_maniskill()


@pytest.mark.parametrize(
    ("benchmark", "task"),
    [("fake", "pick-place"), ("robosuite", "Lift"), ("libero", "libero_object/0"), ("maniskill", "PickCube-v1")],
)
async def test_a_45_degree_yaw_is_reached_within_3_degrees(client_factory, benchmark: str, task: str):
    _simulator_available(benchmark)
    async with client_factory(benchmark=benchmark, task=task) as client:
        opening = await call_ok(client, "reset")
        assert opening["action"]["orientation_control"] is True
        assert "extrinsic" in opening["action"]["orientation"]
        hand, (roll, pitch, yaw) = opening["state"]["hand_pos"], opening["state"]["hand_rpy"]
        turned = await call_ok(
            client, "step", target=hand, gripper=-1, max_steps=80, tolerance=0.005, orientation=[roll, pitch, yaw + 45]
        )
        held = await call_ok(client, "step", target=hand, gripper=-1, max_steps=5)  # no orientation: it holds
    assert turned["reached"] and turned["angle_error"] <= 3.0 and turned["steps"] < 80, turned
    measured = held["state"]["hand_rpy"][2]
    assert abs((measured - (yaw + 45) + 180) % 360 - 180) <= 3.0, (yaw, measured)


async def test_orientation_is_refused_where_the_arm_has_none(client_factory):
    async with client_factory(benchmark="metaworld", task="pick-place-v3") as client:
        opening = await call_ok(client, "reset")
        message = await call_error(
            client, "step", target=opening["state"]["hand_pos"], gripper=-1, orientation=[180, 0, 45]
        )
        assert opening["action"]["orientation_control"] is False
        assert "orientation is not controllable on metaworld" in message and "position-only" in message
        assert (await call_ok(client, "step", target=opening["state"]["hand_pos"], gripper=-1))["steps"] == 1


@pytest.mark.parametrize(
    ("task", "blocked_target"),
    [
        ("pick-place", [-0.2, 0.1, 0.2]),  # the fake's post
    ],
)
async def test_a_target_inside_a_wall_stalls_early(client_factory, task: str, blocked_target: list[float]):
    async with client_factory(task=task) as client:
        await call_ok(client, "reset")
        result = await call_ok(client, "step", target=blocked_target, gripper=-1, max_steps=300, tolerance=0.002)
    assert result["stalled"] and not result["reached"] and result["steps"] < 30 + 20, result


async def test_metaworlds_wall_stops_the_hand_and_the_call_returns_early(client_factory):
    async with client_factory(benchmark="metaworld", task="reach-wall-v3") as client:
        opening = await call_ok(client, "reset")
        hand = opening["state"]["hand_pos"]
        # The wall stands between the hand and the far side of the table: aim straight through it, low.
        result = await call_ok(client, "step", target=[hand[0], 0.9, 0.08], gripper=-1, max_steps=400)
    assert result["stalled"] and result["steps"] < 150, result


async def test_waypoints_solve_a_pick_and_place_in_one_call_and_replay(client_factory, tmp_path: Path):
    async with client_factory() as client:
        state = (await call_ok(client, "reset", seed=4))["state"]
        cube, goal = state["cube_pos"], state["goal_pos"]
        above = [cube[0], cube[1], 0.1]
        result = await call_ok(
            client,
            "step",
            target=above,
            gripper=-1,
            max_steps=60,
            tolerance=0.003,
            waypoints=[
                {"target": cube, "gripper": -1, "max_steps": 60, "tolerance": 0.002},
                {"target": cube, "gripper": 1, "max_steps": 2},
                {"target": [cube[0], cube[1], 0.1], "gripper": 1, "max_steps": 60, "tolerance": 0.003},
                {"target": [goal[0], goal[1], 0.1], "gripper": 1, "max_steps": 60, "tolerance": 0.003},
                {"target": goal, "gripper": 1, "max_steps": 60, "tolerance": 0.002},
            ],
        )
        verdict = await call_ok(client, "check_success")
    assert result["success"] and verdict["success"] and len(result["segments"]) == 6
    assert result["steps"] == sum(s["steps"] for s in result["segments"]) == verdict["succeeded_at_step"]
    assert "state" in result and "state" not in result["segments"][0], "the final state once"
    episode = load_episode(session_dir(tmp_path) / "episode.json")
    assert len(episode["actions"]) == 6
    report = await replay(episode)
    assert report["success"] and report["success_step"] == episode["steps"]


async def test_a_chain_stops_at_the_first_segment_that_misses(client_factory):
    async with client_factory() as client:
        await call_ok(client, "reset")
        result = await call_ok(
            client,
            "step",
            target=[0.1, 0.0, 0.2],
            gripper=-1,
            max_steps=3,  # too few to get there: the chain stops here
            waypoints=[{"target": [0.1, 0.1, 0.2], "gripper": -1, "max_steps": 50}],
        )
    assert len(result["segments"]) == 1 and not result["segments"][0]["reached"]
    assert any("did not reach its target" in note for note in result["notes"])


async def test_the_episode_limit_is_configurable_and_recorded(client_factory, tmp_path: Path):
    async with client_factory(benchmark="metaworld", task="reach-v3", max_episode_steps=620) as client:
        opening = await call_ok(client, "reset")
        goal = opening["state"]["goal_pos"]
        await call_ok(client, "step", target=opening["state"]["hand_pos"], gripper=-1, max_steps=500)
        past = await call_ok(client, "step", target=goal, gripper=-1, max_steps=110, tolerance=0.005)
    assert opening["action"]["max_episode_steps"] == 620
    assert past["t"] > 500 and past["success"], "MetaWorld's own 500-step limit no longer applies"
    folder = session_dir(tmp_path)
    assert json.loads((folder / "meta.json").read_text())["max_episode_steps"] == 620
    assert json.loads((folder / "episode.json").read_text())["max_episode_steps"] == 620
    assert (await replay(load_episode(folder / "episode.json")))["success"], "replay honours the limit it records"
