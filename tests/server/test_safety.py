"""The safety supervisor through a real MCP client: a slam stops the segment at once, and says why.

Every workspace is honest (the hand cannot be sent below the table), except where the task
needs the hand low: MetaWorld's pick-out-of-hole-v3 lets it down to z = -0.05 to reach into the
hole, so driving it down beside the hole slams it into the table (real MuJoCo contact, hundreds
of newtons from MetaWorld's stiff mocap). The scripted pick-and-place of pick-place-v3 never
touches the table. The fake's toy contact model makes the other checks fast, and shows that
without limits nothing changes.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from faea.adapters.safety import DEFAULT_LIMITS, SafetyLimitError, SafetyLimits, parse_limits
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.skills.agent import solve
from tests.conftest import call_ok, connect, session_dir

pytestmark = pytest.mark.anyio
SLAM_TASK = "pick-out-of-hole-v3"
SLAM = {"target": [-0.2, 0.6, -0.05], "gripper": -1, "max_steps": 100}  # beside the hole, down through the table


@pytest.mark.parametrize(("limits", "tripped"), [("force=100", "force"), ("collision=100", "collision")])
async def test_a_slam_into_the_table_trips_the_limit_and_stops_the_segment(tmp_path: Path, limits: str, tripped: str):
    async with connect(tmp_path / "free", benchmark="metaworld", task=SLAM_TASK) as client:
        await call_ok(client, "reset")
        unchecked = await call_ok(client, "step", **SLAM)
    async with connect(tmp_path / "safe", benchmark="metaworld", task=SLAM_TASK, safety=parse_limits(limits)) as client:
        await call_ok(client, "reset")
        stopped = await call_ok(client, "step", **SLAM)
        x, y, _ = stopped["state"]["hand_pos"]
        after = await call_ok(client, "step", target=[x, y, 0.2], gripper=-1, max_steps=60, tolerance=0.01)
    assert unchecked["stalled"] and "safety" not in unchecked, "unchecked, the hand presses on until it stalls"
    assert stopped["steps"] < unchecked["steps"] and not stopped.get("stalled")
    safety = stopped["safety"]
    assert safety["limit"] == tripped and safety["value"] > 100 and safety["max"] == 100 and safety["unit"] == "N"
    assert safety["body"].startswith("body "), "this task's table is an unnamed body welded to the world"
    assert safety["step"] == stopped["t"] == stopped["steps"], "the step that broke the limit is the last one run"
    assert any("safety supervisor stopped" in note for note in stopped["notes"])
    assert after["reached"] and "safety" not in after, "the try goes on: backing off (straight up) is allowed"
    meta = json.loads((session_dir(tmp_path / "safe") / "meta.json").read_text())
    assert meta["safety_violations"] == 1 and meta["safety"]["violations"] == {tripped: 1}
    assert (
        meta["safety"]["events"][0]["step"] == safety["step"]
        and meta["safety_limits"] == parse_limits(limits).describe()
    )


async def test_the_scripted_pick_and_place_stays_within_a_table_limit(tmp_path: Path):
    async with connect(
        tmp_path, benchmark="metaworld", task="pick-place-v3", safety=parse_limits("collision=5")
    ) as client:
        report = await solve(client, "metaworld", "pick-place-v3", video=False)
    meta = json.loads((session_dir(tmp_path) / "meta.json").read_text())
    assert report["success"] and meta["safety_violations"] == 0
    assert meta["safety"]["peaks"]["collision"] < 5


async def test_a_chain_stops_at_the_violation_and_its_episode_replays(tmp_path: Path):
    limits = SafetyLimits(force=50.0)
    async with connect(tmp_path, safety=limits) as client:
        state = (await call_ok(client, "reset", seed=4))["state"]
        cube, goal = state["cube_pos"], state["goal_pos"]
        result = await call_ok(
            client,
            "step",
            target=[cube[0], cube[1], 0.0],  # down onto the fake's table at full speed: about 160 N
            gripper=-1,
            max_steps=60,
            waypoints=[{"target": goal, "gripper": -1, "max_steps": 60}],
        )
        await call_ok(client, "step", target=cube, gripper=-1, max_steps=60, tolerance=0.002)
        await call_ok(client, "step", target=cube, gripper=1, max_steps=2)
        placed = await call_ok(client, "step", target=goal, gripper=1, max_steps=60, tolerance=0.002)
    assert len(result["segments"]) == 1 and result["segments"][0]["safety"]["limit"] == "force"
    assert result["safety"]["body"] == "table" and result["safety"]["value"] > 50
    assert any("the safety supervisor stopped segment 1 of 2" in note for note in result["notes"])
    assert placed["success"]
    episode = load_episode(session_dir(tmp_path) / "episode.json")
    assert episode["safety_limits"] == {"force": 50.0}
    assert (await replay(episode))["success"], "the stopped segment is recorded with the steps it ran"


async def test_without_limits_nothing_changes(tmp_path: Path):
    moves = [
        {"target": [0.1, 0.1, 0.0], "gripper": -1, "max_steps": 40},
        {"target": [0.0, 0.0, 0.2], "gripper": -1, "max_steps": 40, "tolerance": 0.002},
    ]
    results = []
    for name, limits in (("off", None), ("watching", SafetyLimits(speed=100.0, force=1e6, collision=1e6))):
        async with connect(tmp_path / name, safety=limits) as client:
            await call_ok(client, "reset")
            results.append([await call_ok(client, "step", **move) for move in moves])
        meta = json.loads((session_dir(tmp_path / name) / "meta.json").read_text())
        assert meta["safety_violations"] == 0
    assert results[0] == results[1], "limits that are never broken change no result"
    assert "safety_limits" not in json.loads((session_dir(tmp_path / "off") / "meta.json").read_text())


def test_limits_parse():
    assert parse_limits("on") == DEFAULT_LIMITS
    assert parse_limits("on,force=80") == SafetyLimits(DEFAULT_LIMITS.speed, 80.0, DEFAULT_LIMITS.collision)
    assert parse_limits("speed=1.5") == SafetyLimits(speed=1.5) and not parse_limits("off").active
    assert parse_limits("speed=1,collision=30").label() == "speed=1,collision=30"
    for bad, why in (("speed=-1", "greater than 0"), ("torque=3", "not a limit"), ("force=x", "not a number")):
        with pytest.raises(SafetyLimitError, match=why):
            parse_limits(bad)
