"""Every tool through a real MCP client session (in process, fake simulator in a real worker)."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pytest

from tests.conftest import call_error, call_ok, session_dir

pytestmark = pytest.mark.anyio


async def test_tools_are_listed_with_schemas(client_factory):
    async with client_factory() as client:
        tools = {t.name: t for t in (await client.list_tools()).tools}
    assert set(tools) == {"reset", "get_obs", "step", "check_success", "record"}
    schema = tools["step"].input_schema
    step = schema["properties"]
    assert step["gripper"]["minimum"] == -1.0 and step["gripper"]["maximum"] == 1.0
    assert step["max_steps"]["maximum"] == 500
    assert step["target"]["minItems"] == step["target"]["maxItems"] == 3
    assert "absolute target" in tools["step"].description
    assert "absolute end-effector" in step["target"]["description"]
    assert {"orientation", "angle_tolerance", "waypoints"} <= set(step)
    assert schema["additionalProperties"] is False
    assert all(d["additionalProperties"] is False for d in schema["$defs"].values()), "waypoints are closed too"
    read_only = {name for name, tool in tools.items() if tool.annotations and tool.annotations.read_only_hint}
    assert read_only == {"get_obs", "check_success"}


async def test_the_server_reports_its_version(client_factory):
    from importlib.metadata import version

    async with client_factory() as client:
        info = client.server_info
    assert info.name == "faea" and info.version == version("faea")


async def test_reset_describes_task_action_space_and_state(client_factory):
    async with client_factory() as client:
        opening = await call_ok(client, "reset")
        again = await call_ok(client, "reset")
        other_seed = await call_ok(client, "reset", seed=7)
    assert opening["try"] == 1 and again["try"] == 2 and other_seed["try"] == 3
    assert opening["instruction"] == "pick up the cube and place it at the goal"
    assert opening["action"]["gripper"].startswith("gripper in [-1, 1]: -1 fully open")
    assert opening["action"]["max_episode_steps"] == 400
    assert opening["state"] == again["state"], "a reset without seed repeats the same scene"
    assert other_seed["state"]["cube_pos"] != opening["state"]["cube_pos"]


async def test_pick_and_place_succeeds_and_writes_episode_and_meta(client_factory, tmp_path: Path):
    async with client_factory() as client:
        state = (await call_ok(client, "reset"))["state"]
        cube, goal = state["cube_pos"], state["goal_pos"]
        reached = await call_ok(client, "step", target=cube, gripper=-1, max_steps=100, tolerance=0.001)
        assert reached["reached"] and reached["steps"] < 100 and not reached["success"]
        await call_ok(client, "step", target=cube, gripper=1, max_steps=2)
        placed = await call_ok(client, "step", target=goal, gripper=1, max_steps=100, tolerance=0.001)
        verdict = await call_ok(client, "check_success")
    assert placed["success"] and verdict["success"]
    folder = session_dir(tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    episode = json.loads((folder / "episode.json").read_text())
    assert meta["success"] and meta["num_tries"] == 1 and meta["steps"] == verdict["succeeded_at_step"]
    assert episode["steps"] == sum(a["steps"] for a in episode["actions"]) == verdict["succeeded_at_step"]
    assert (folder / "episodes" / "try-1.json").exists()


async def test_one_raw_control_step(client_factory):
    async with client_factory() as client:
        hand = (await call_ok(client, "reset"))["state"]["hand_pos"]
        result = await call_ok(client, "step", target=[hand[0] + 0.1, hand[1], hand[2]], gripper=-1)
    assert result["steps"] == 1 and result["t"] == 1 and not result["reached"]
    assert result["state"]["hand_pos"][0] == pytest.approx(hand[0] + 0.02)  # the fake's speed limit


async def test_get_obs_state_and_image(client_factory):
    async with client_factory() as client:
        await call_ok(client, "reset")
        text_only = await client.call_tool("get_obs", {})
        with_image = await client.call_tool("get_obs", {"camera": "top", "width": 64, "height": 32})
    assert len(text_only.content) == 1 and json.loads(text_only.content[0].text)["t"] == 0
    image = with_image.content[1]
    assert image.type == "image" and image.mime_type == "image/png"
    png = base64.b64decode(image.data)
    assert png.startswith(b"\x89PNG") and int.from_bytes(png[16:20], "big") == 64
    assert int.from_bytes(png[20:24], "big") == 32


async def test_record_writes_h264_video(client_factory, tmp_path: Path):
    from tests.server.video_probe import probe

    async with client_factory() as client:
        await call_ok(client, "reset")
        started = await call_ok(client, "record", action="start", camera="top", width=64, height=64)
        await call_ok(client, "step", target=[0.1, 0.1, 0.1], gripper=-1, max_steps=20)
        stopped = await call_ok(client, "record", action="stop")
    assert stopped["path"] == started["path"] and stopped["frames"] == 21
    info = probe(Path(stopped["path"]))
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p" and (info["width"], info["height"]) == (64, 64)
    meta = json.loads((session_dir(tmp_path) / "meta.json").read_text())
    video = str(Path(stopped["path"]).relative_to(session_dir(tmp_path)))
    assert meta["videos"] == [video] and meta["video_cameras"] == {video: "top"}
    assert meta["video_playback"] == {video: {"steps_per_s": 20.0, "slowdown": 1.0, "fps": 20.0}}
    assert (
        info["fps"] == 20.0 and info["frames"] == 21 and info["comment"].endswith("20 Hz control at 20 fps: real time")
    )


def test_videos_play_at_most_30_fps_every_control_step_a_frame():
    from faea.server.session.recordings import playback

    metaworld = playback(80.0)  # MetaWorld's control rate: slower than real time, said so
    assert (metaworld.every, metaworld.fps, metaworld.slowdown) == (1, 30.0, 2.67)
    assert 52 / metaworld.steps_per_s == pytest.approx(1.73, abs=0.01), "a 52-step try lasts about 2 s"
    assert "2.67x slower than real time" in metaworld.note()
    libero = playback(20.0)
    assert (libero.every, libero.fps, libero.slowdown) == (1, 20.0, 1.0) and "real time" in libero.note()
    long = playback(80.0, steps=10_000)  # a replay longer than the frame cap keeps every 4th step
    assert long.every == 4 and long.fps == 20.0 and long.slowdown == 1.0
    solve = playback(80.0, steps=52)  # a replay of a short try lasts about 2 s
    assert (solve.every, solve.fps, solve.slowdown) == (1, 26.0, 3.08) and 52 / solve.steps_per_s == 2.0
    short = playback(20.0, steps=12)  # slowed too, but kept at 10 frames a second at least
    assert (short.fps, short.slowdown) == (10.0, 2.0)


async def test_repeated_recordings_of_one_try_get_their_own_files(client_factory, tmp_path: Path):
    async with client_factory() as client:
        await call_ok(client, "reset")
        paths = []
        for _ in range(3):  # the same try, the same step count: t0 each time
            paths.append((await call_ok(client, "record", action="start", width=32, height=32))["path"])
            await call_ok(client, "record", action="stop")
    folder = session_dir(tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    assert len(set(paths)) == 3 and all(Path(p).exists() for p in paths)
    assert meta["videos"] == ["videos/try-1-t0.mp4", "videos/try-1-t0-2.mp4", "videos/try-1-t0-3.mp4"]


async def test_huge_values_are_echoed_capped(client_factory, tmp_path: Path):
    huge = "c" * (4 << 20)
    async with client_factory() as client:
        await call_ok(client, "reset")
        message = await call_error(client, "get_obs", camera=huge)
        unknown = await call_error(client, "step", target=[0, 0, 0.1], gripper=0, **{huge: 1})
    assert len(message) < 1000 and len(unknown) < 1000 and "more characters" in message
    log = (session_dir(tmp_path) / "tool_calls.jsonl").read_text()
    assert len(log) < 20_000, "the log keeps a capped copy of what the client sent"


async def test_every_call_is_logged(client_factory, tmp_path: Path):
    async with client_factory() as client:
        await call_error(client, "get_obs")
        await call_ok(client, "reset", seed=3)
        await call_ok(client, "step", target=[0, 0, 0.1], gripper=0.5, max_steps=3)
    lines = [json.loads(x) for x in (session_dir(tmp_path) / "tool_calls.jsonl").read_text().splitlines()]
    assert [line["tool"] for line in lines] == ["get_obs", "reset", "step"]
    assert lines[0]["error"].startswith("no try is running") and lines[0]["result"] is None
    assert lines[1]["arguments"] == {"seed": 3, "task": None} and '"try":1' in lines[1]["result"]
    assert lines[2]["arguments"]["target"] == [0, 0, 0.1] and lines[2]["duration_ms"] >= 0
    assert all({"time", "session", "tool", "arguments", "result", "duration_ms", "error"} <= set(x) for x in lines)
    assert json.loads(lines[2]["result"])["state"] == json.loads(lines[1]["result"])["state"] | {
        "hand_pos": json.loads(lines[2]["result"])["state"]["hand_pos"]
    }, "results are logged whole, not cut"
    assert lines[0]["session"] != "local", "the session id is logged as a digest"


async def test_meta_counts_every_call_as_it_happens(client_factory, tmp_path: Path):
    async with client_factory() as client:
        await call_ok(client, "reset")
        for n in range(2, 6):
            await call_ok(client, "get_obs")
            meta = json.loads((session_dir(tmp_path) / "meta.json").read_text())
            assert meta["tool_calls"] == n
        await call_error(client, "step", target=[0, 0], gripper=0)
        assert json.loads((session_dir(tmp_path) / "meta.json").read_text())["tool_calls"] == 6


# --- bad input: a clear error, and the session keeps working ---------------------------------


async def test_calls_before_reset_say_to_reset(client_factory):
    async with client_factory() as client:
        for tool, arguments in [
            ("step", {"target": [0, 0, 0.1], "gripper": 0}),
            ("get_obs", {}),
            ("check_success", {}),
            ("record", {"action": "start"}),
        ]:
            message = await call_error(client, tool, **arguments)
            assert "call reset first" in message
        assert (await call_ok(client, "reset"))["try"] == 1


@pytest.mark.parametrize(
    ("arguments", "expected"),
    [
        ({"target": [0.0, 0.1], "gripper": 0}, "`target` = [0.0, 0.1]: List should have at least 3 items"),
        ({"target": [0.0, 0.1, 0.1, 0.0], "gripper": 0}, "a list of exactly 3 numbers"),
        # JSON has no inf/NaN: the client sends null, which the schema refuses
        ({"target": [0.0, float("inf"), 0.1], "gripper": 0}, "`target[1]` = None: null is not a number"),
        ({"target": [0.0, 0.0, 0.1], "gripper": 1.5}, "less than or equal to 1 (valid: a number in [-1.0, 1.0]"),
        ({"target": [0.0, 0.0, 0.1], "gripper": 0, "max_steps": 501}, "less than or equal to 500"),
        ({"target": [0.0, 0.0, 0.1], "gripper": 0, "max_steps": 0}, "greater than or equal to 1"),
        ({"target": [0.0, 0.0, 0.1], "gripper": 0, "tolerance": -0.1}, "greater than 0"),
        ({"target": "up", "gripper": 0}, "valid list"),
        ({"target": [0.0, 0.0, 0.1], "gripper": 0, "speed": 2}, "step has no argument 'speed'; its arguments are:"),
        ({"target": [0.0, 0.0, 0.1], "gripper": 0, "orientation": [0, 0]}, "`orientation`"),
        (
            {"target": [0.0, 0.0, 0.1], "gripper": 0, "waypoints": [{"target": [0, 0, 0.1], "grip": 1}]},
            "`waypoints.0.gripper`",
        ),
        # Strict JSON types: no string or boolean is taken as a number.
        ({"target": [0.0, 0.0, 0.1], "gripper": 0, "max_steps": "5"}, "`max_steps` = '5': a string is not an integer"),
        ({"target": [0.0, 0.0, 0.1], "gripper": True}, "`gripper` = True: a boolean is not a number"),
        ({"target": [0.0, True, 0.1], "gripper": 0}, "`target[1]` = True: a boolean is not a number"),
        (
            {
                "target": [0.0, 0.0, 0.1],
                "gripper": 0,
                "waypoints": [{"target": [0, 0, 0.1], "gripper": 1, "max_steps": "3"}],
            },
            "`waypoints[0].max_steps` = '3': a string is not an integer",
        ),
        # A missing argument is said to be missing (not shown as the whole object it is missing from).
        ({"target": [0.0, 0.0, 0.1]}, "`gripper` is missing (valid: a number in [-1.0, 1.0]"),
        # An exclusive bound is written as one.
        ({"target": [0.0, 0.0, 0.1], "gripper": 0, "tolerance": 0}, "(valid: a number in (0.0, 0.5]"),
    ],
)
async def test_bad_step_arguments(client_factory, arguments, expected):
    async with client_factory() as client:
        await call_ok(client, "reset")
        message = await call_error(client, "step", **arguments)
        assert expected in message
        assert "errors.pydantic.dev" not in message and "Call step again" in message
        still = await call_ok(client, "step", target=[0, 0, 0.1], gripper=0)
    assert still["steps"] == 1


async def test_a_seed_is_an_integer_never_a_boolean_or_a_string(client_factory):
    async with client_factory() as client:
        assert "`seed` = True: a boolean is not an integer" in await call_error(client, "reset", seed=True)
        assert "`seed` = '3': a string is not an integer" in await call_error(client, "reset", seed="3")
        assert "`depth` = 1: an integer is not a boolean" in await call_error(client, "get_obs", depth=1)
        assert (await call_ok(client, "reset", seed=3))["seed"] == 3


async def test_unknown_arguments_are_refused_on_every_tool(client_factory):
    async with client_factory() as client:
        assert "reset has no argument 'sed'" in await call_error(client, "reset", sed=3)
        await call_ok(client, "reset")
        message = await call_error(client, "get_obs", camera="top", scale=2)
        assert "'scale'" in message and "camera, width, height" in message


async def test_target_outside_workspace_is_clipped_and_said(client_factory):
    async with client_factory() as client:
        opening = await call_ok(client, "reset")
        result = await call_ok(client, "step", target=[5.0, 0.0, -1.0], gripper=0, max_steps=100, tolerance=0.001)
    high, low = opening["action"]["position_high"], opening["action"]["position_low"]
    assert result["clipped_target"] == [high[0], 0.0, low[2]]
    assert any("clipped" in note for note in result["notes"]) and result["reached"]


async def test_unknown_camera_lists_valid_ones(client_factory):
    async with client_factory() as client:
        await call_ok(client, "reset")
        assert "valid cameras: top" in await call_error(client, "get_obs", camera="front")
        assert "valid cameras: top" in await call_error(client, "record", action="start", camera="front")
        assert (await call_ok(client, "get_obs"))["t"] == 0


async def test_record_stop_without_start_and_double_start(client_factory):
    async with client_factory() as client:
        await call_ok(client, "reset")
        assert "no recording is running" in await call_error(client, "record", action="stop")
        await call_ok(client, "record", action="start")
        assert "already running" in await call_error(client, "record", action="start")
        assert (await call_ok(client, "record", action="stop"))["frames"] == 1
        assert "multiple of 2" in await call_error(client, "record", action="start", width=63)


async def test_episode_step_limit_is_enforced(client_factory):
    async with client_factory() as client:
        await call_ok(client, "reset")
        await call_ok(client, "step", target=[0, 0, 0.1], gripper=0, max_steps=399)
        last = await call_ok(client, "step", target=[0, 0, 0.1], gripper=0, max_steps=10)
        message = await call_error(client, "step", target=[0, 0, 0.1], gripper=0)
        assert (await call_ok(client, "reset"))["try"] == 2
    assert last["steps"] == 1 and last["steps_left"] == 0
    assert any("only 1 control steps were left" in note for note in last["notes"])
    assert "episode limit" in message and "reset" in message


async def test_clipping_and_the_episode_limit_are_both_said(client_factory):
    async with client_factory() as client:
        await call_ok(client, "reset")
        await call_ok(client, "step", target=[0, 0, 0.1], gripper=0, max_steps=395)
        last = await call_ok(client, "step", target=[9.0, 0, 0.1], gripper=0, max_steps=10)
    notes = " | ".join(last["notes"])
    assert "clipped" in notes and "only 5 control steps were left" in notes


async def test_task_switch_is_refused_unless_allowed(client_factory):
    async with client_factory() as client:
        message = await call_error(client, "reset", task="reach")
        assert "--allow-task-switch" in message
        assert (await call_ok(client, "reset"))["task"] == "pick-place"
    async with client_factory(allow_task_switch=True) as client:
        switched = await call_ok(client, "reset", task="reach")
        assert switched["task"] == "reach" and "cube_pos" not in switched["state"]
        assert "unknown task 'nope'" in await call_error(client, "reset", task="nope")
        assert (await call_ok(client, "reset"))["task"] == "reach", "a bad task name does not stick"
        assert "unknown task '--help'" in await call_error(client, "reset", task="--help")
        assert (await call_ok(client, "check_success"))["try"] == 2
        assert "stays on task 'reach'" in await call_error(client, "reset", task="fail-start")
        assert (await call_ok(client, "reset"))["task"] == "reach", "a task that cannot start does not stick"


def test_non_finite_numbers_are_refused_when_a_segment_is_made():
    """Non-finite values cannot cross JSON, but an in-process caller can pass them: refused at the edge."""
    from pydantic import ValidationError

    from faea.contract.segment import Segment

    for fields in (
        {"target": [0, float("nan"), 0.1], "gripper": 0.0},
        {"target": [0, 0, 0.1], "gripper": float("nan")},
        {"target": [0, 0, 0.1], "gripper": 0.0, "tolerance": float("inf")},
        {"target": [0, 0, 0.1], "gripper": 0.0, "orientation": [180, 0, float("nan")]},
    ):
        with pytest.raises(ValidationError, match="finite number"):
            Segment(**fields)
    assert Segment(target=[0, 0, 0.1], gripper=0.0).max_steps == 1


async def test_try_limit_refuses_further_resets(client_factory):
    async with client_factory(max_tries=2) as client:
        assert (await call_ok(client, "reset"))["tries_left"] == 1
        assert (await call_ok(client, "reset"))["tries_left"] == 0
        assert "try limit of this run (2 tries)" in await call_error(client, "reset")
        assert (await call_ok(client, "check_success"))["try"] == 2, "the last try keeps working"


async def test_tool_descriptions_are_dedented_prose(client_factory):
    async with client_factory() as client:
        tools = (await client.list_tools()).tools
    for tool in tools:
        assert tool.description and not any(line.startswith(" ") for line in tool.description.splitlines()), tool.name
        assert tool.output_schema and tool.output_schema["type"] == "object", "typed results (faea.contract)"
