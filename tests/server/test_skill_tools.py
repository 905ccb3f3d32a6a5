"""The skill tier (`faea serve --tools skills`): skill tools beside the five primitives, each one logged
call made of the session's own steps, with a typed outcome."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from faea.agent_config import SIM_TOOLS, SKILL_TOOLS
from faea.contract.skills import NEXT_MOVES, SKILLS, FailureReason, table_markdown
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from tests.conftest import call_ok, session_dir

pytestmark = pytest.mark.anyio


async def test_the_primitive_tier_serves_five_tools_and_the_skill_tier_the_skills_beside_them(client_factory):
    async with client_factory() as client:
        assert sorted(t.name for t in (await client.list_tools()).tools) == sorted(SIM_TOOLS)
    async with client_factory(tools="skills") as client:
        listed = {t.name: t for t in (await client.list_tools()).tools}
    assert set(listed) == {*SIM_TOOLS, *SKILL_TOOLS} and set(SKILL_TOOLS) == set(SKILLS)
    place = listed["place"]
    assert place.input_schema["properties"]["relation"]["enum"] == ["on", "in", "at", "beside", "above", "aside"]
    assert set(place.input_schema["required"]) == {"object", "target"}
    assert "pick it first" in place.description and place.output_schema["properties"]["reason"]


async def test_bad_names_and_missing_fixtures_are_typed_failures_that_say_what_is_valid(client_factory, tmp_path: Path):
    async with client_factory(tools="skills") as client:
        opening = await call_ok(client, "reset")
        unknown = await call_ok(client, "pick", object="mug")
        assert unknown["outcome"] == "failed" and unknown["reason"] == FailureReason.UNKNOWN_NAME.value
        assert "valid: cube" in unknown["detail"] and unknown["next"] == NEXT_MOVES[FailureReason.UNKNOWN_NAME]
        assert unknown["step_calls"] == 0 and unknown["t"] == 0 and unknown["state"] == opening["state"]
        no_fixture = await call_ok(client, "open", fixture="drawer")
        assert no_fixture["reason"] == "no_such_fixture" and "no articulated fixture" in no_fixture["detail"]
        not_held = await call_ok(client, "place", object="cube", target="post")
        assert not_held["reason"] == "not_held" and "pick" in not_held["next"]
        itself = await call_ok(client, "push", object="cube", target="cube")
        assert itself["reason"] == "unknown_name" and "cannot go on or in itself" in itself["detail"]
        assert (await call_ok(client, "get_obs"))["t"] == 0, "a refused skill runs no step"
    logged = [json.loads(line) for line in (session_dir(tmp_path) / "tool_calls.jsonl").read_text().splitlines()]
    assert [c["tool"] for c in logged] == ["reset", "pick", "open", "place", "push", "get_obs"]


async def test_a_skill_runs_as_the_sessions_own_steps_in_one_logged_call(client_factory, tmp_path: Path):
    async with client_factory(tools="skills") as client:
        limit = (await call_ok(client, "reset"))["action"]["max_episode_steps"]
        picked = await call_ok(client, "pick", object="cube")
        assert picked["step_calls"] >= 1 and picked["steps"] == picked["t"] > 0
        assert picked["outcome"] in ("done", "failed") and (picked["outcome"] == "done") == (
            picked.get("reason") is None
        )
        after = await call_ok(client, "get_obs")
        assert after["t"] == picked["t"] and picked["steps_left"] == limit - picked["t"]
    logged = [json.loads(line) for line in (session_dir(tmp_path) / "tool_calls.jsonl").read_text().splitlines()]
    assert [c["tool"] for c in logged] == ["reset", "pick", "get_obs"], "the skill's steps are inside its one call"


async def test_libero_pick_and_place_through_the_skill_tier_is_recorded_and_replays(client_factory, tmp_path: Path):
    async with client_factory(benchmark="libero", task="libero_object/0", seed=5, tools="skills") as client:
        await call_ok(client, "reset")
        picked = await call_ok(client, "pick", object="alphabet_soup_1")
        assert picked["outcome"] == "done", picked
        placed = await call_ok(
            client, "place", object="alphabet_soup_1", target="basket_1_contain_region", relation="in"
        )
        assert placed["outcome"] == "done" and placed["t"] == picked["t"] + placed["steps"], placed
        verdict = await call_ok(client, "check_success")
    assert verdict["success"]
    episode = load_episode(session_dir(tmp_path) / "episode.json")
    assert sum(a["steps"] for a in episode["actions"]) == placed["t"], "every control step the skills ran is recorded"
    assert (await replay(episode))["success"], "replay re-runs the skills' steps and confirms the success"


async def test_the_skill_table_is_a_resource_and_each_skill_tool_says_little(client_factory):
    async with client_factory(tools="skills") as client:
        table = await client.read_resource("faea://skills/table")
        listed = {t.name: t for t in (await client.list_tools()).tools}
    assert table.contents[0].text == table_markdown()
    assert '| On(o, t) | pick(o), then place(o, t, relation="on")' in table.contents[0].text
    for name in SKILLS:  # every request resends each tool's description and schema: they stay short
        assert len(listed[name].description or "") <= 200, (name, listed[name].description)
