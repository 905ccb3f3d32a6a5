"""The MCP conventions hosts use, through a real MCP client: every tool's structured result validated against
its declared output schema on all five benchmarks, the prompts, the resources, the video's resource link,
and progress during a long step."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import jsonschema
import pytest

from tests.conftest import call_ok, connect, import_or_skip, require_maniskill

pytestmark = pytest.mark.anyio

BENCHMARKS = [
    ("fake", "pick-place", "top"),
    ("metaworld", "pick-place-v3", "corner"),
    ("libero", "libero_object/0", "agentview"),
    ("robosuite", "Lift", "frontview"),
    ("maniskill", "PickCube-v1", "base_camera"),
]
NEEDS = {"metaworld": "metaworld", "libero": "libero", "robosuite": "robosuite"}


@pytest.mark.parametrize(("benchmark", "task", "camera"), BENCHMARKS, ids=[b for b, _, _ in BENCHMARKS])
async def test_every_result_is_structured_and_matches_its_schema(
    tmp_path: Path, benchmark: str, task: str, camera: str
):
    if benchmark == "maniskill":
        require_maniskill()
    elif benchmark in NEEDS:
        import_or_skip(NEEDS[benchmark], f"{benchmark} is not installed")
    async with connect(tmp_path, benchmark=benchmark, task=task) as client:
        tools = {t.name: t for t in (await client.list_tools()).tools}
        assert all(tool.output_schema for tool in tools.values()), "every tool declares its output"
        opening = await call_ok(client, "reset")
        hand = opening["state"]["hand_pos"]
        calls = [
            ("get_obs", {}),
            ("get_obs", {"camera": camera, "width": 64, "height": 64}),
            ("record", {"action": "start", "camera": camera, "width": 64, "height": 64}),
            ("step", {"target": hand, "gripper": -1, "max_steps": 3, "waypoints": [{"target": hand, "gripper": 1}]}),
            ("check_success", {}),
            ("record", {"action": "stop"}),
        ]
        results = [("reset", await client.call_tool("reset", {}))]
        results += [(name, await client.call_tool(name, arguments)) for name, arguments in calls]
    for name, result in results:
        assert not result.is_error, (name, result.content[0].text)
        jsonschema.validate(result.structured_content, tools[name].output_schema)
        assert json.loads(result.content[0].text) == result.structured_content, "the text is the same JSON"
    action = results[0][1].structured_content["action"]
    assert isinstance(action["position_low"], list) and action["control_hz"] > 0 and "gripper" in action


async def test_prompts_are_filled_from_the_served_task(tmp_path: Path):
    async with connect(tmp_path, task="pick-place", max_tries=4) as client:
        names = {p.name for p in (await client.list_prompts()).prompts}
        coaching = await client.get_prompt("coaching")
        pilot = await client.get_prompt("pilot", {"max_tries": "7"})
    assert names == {"baseline", "coaching", "pilot"}
    text = coaching.messages[0].content.text
    assert "pick up the cube and place it at the goal" in text and "Coaching Tips" in text and "`pick-place`" in text
    assert "at most 7 tries" in pilot.messages[0].content.text


async def test_resources_the_catalogue_the_contract_and_the_sessions_own_files(tmp_path: Path):
    async with connect(tmp_path) as client:
        listed = {str(r.uri) for r in (await client.list_resources()).resources}
        templates = {t.uri_template for t in (await client.list_resource_templates()).resource_templates}
        catalogue = json.loads((await client.read_resource("faea://tasks")).contents[0].text)
        contract = (await client.read_resource("faea://docs/tools")).contents[0].text
        await call_ok(client, "reset")
        await call_ok(client, "record", action="start", width=32, height=32)
        await call_ok(client, "step", target=[0.1, 0.1, 0.2], gripper=-1, max_steps=5)
        stopped = await client.call_tool("record", {"action": "stop"})
        meta = json.loads((await client.read_resource("faea://session/meta.json")).contents[0].text)
        (link,) = [block for block in stopped.content if block.type == "resource_link"]
        video = (await client.read_resource(str(link.uri))).contents[0]
    assert {"faea://tasks", "faea://docs/tools"} <= listed
    assert {"faea://session/{name}", "faea://session/videos/{name}"} <= templates
    assert {
        "id": "pick-place",
        "suite": "fake",
        "instruction": "pick up the cube and place it at the goal",
    } in catalogue
    assert contract.startswith("# The tool contract")
    assert meta["num_tries"] == 1 and stopped.structured_content["uri"] == str(link.uri)
    assert base64.b64decode(video.blob)[4:8] == b"ftyp", "the video's own bytes (an mp4)"


async def test_a_long_step_reports_its_progress(tmp_path: Path):
    seen: list[tuple[float, float | None, str | None]] = []

    async def progress(done: float, total: float | None, message: str | None) -> None:
        seen.append((done, total, message))

    async with connect(tmp_path, task="slow") as client:  # 20 ms a control step: 150 steps take 3 s
        await call_ok(client, "reset")
        arguments = {"target": [0.25, 0.25, 0.3], "gripper": -1, "max_steps": 150}
        result = await client.call_tool("step", arguments, progress_callback=progress)
        quick = []
        await client.call_tool("step", {**arguments, "max_steps": 5}, progress_callback=lambda *a: quick.append(a))
    assert not result.is_error and len(seen) >= 3, seen
    assert [s[0] for s in seen] == sorted(s[0] for s in seen) and all(s[1] == 150 for s in seen)
    assert 0 < seen[0][0] < 150 and "of at most 150 control steps" in (seen[0][2] or "")
    assert not quick, "a step under a second says nothing"
