"""`faea debug`, the REPL over the tools: its parser, a whole session, and Ctrl-C during a call."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from faea.launcher.debug import UsageError, parse
from faea.launcher.run import API_KEY_VARIABLES
from tests.conftest import faea_command


def _debug(tmp_path: Path, task: str, *options: str) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES}
    return subprocess.Popen(
        faea_command("debug", "--benchmark", "fake", "--task", task, "--out", str(tmp_path), *options),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("reset 3", ("reset", {"seed": 3})),
        ("obs top", ("get_obs", {"camera": "top"})),
        (
            "step 0 0.1 0.2 1 20 0.005",
            ("step", {"target": [0.0, 0.1, 0.2], "gripper": 1.0, "max_steps": 20, "tolerance": 0.005}),
        ),
        ("step 0 0.1 0.2 closed", ("step", {"target": [0.0, 0.1, 0.2], "gripper": 1.0, "max_steps": 100})),
        ("step 0 0.1 0.2 open 50", ("step", {"target": [0.0, 0.1, 0.2], "gripper": -1.0, "max_steps": 50})),
        ("reset 2 task=libero_goal/3", ("reset", {"seed": 2, "task": "libero_goal/3"})),
        ("success", ("check_success", {})),
        ("record start top", ("record", {"action": "start", "camera": "top"})),
        ("get_obs", ("get_obs", {})),
        ("check_success", ("check_success", {})),
        (
            "step 0 0 0.2 -1 30 yaw=45",
            ("step", {"target": [0.0, 0.0, 0.2], "gripper": -1.0, "max_steps": 30, "orientation": [180.0, 0.0, 45.0]}),
        ),
        (
            'call step {"target": [0, 0, 0.2], "gripper": -1, "waypoints": []}',
            ("step", {"target": [0, 0, 0.2], "gripper": -1, "waypoints": []}),
        ),
        ("skill pick bowl_1", ("pick", {"object": "bowl_1"})),
        ("skill place bowl_1 plate_1", ("place", {"object": "bowl_1", "target": "plate_1"})),
        (
            "skill place bowl_1 basket_region in",
            ("place", {"object": "bowl_1", "target": "basket_region", "relation": "in"}),
        ),
        ("skill turn_on stove_1", ("turn_on", {"fixture": "stove_1"})),
        ("", None),
    ],
)
def test_debug_repl_parses_commands(line, expected):
    assert parse(line) == expected


def test_debug_repl_suggests_the_command_meant():
    with pytest.raises(UsageError, match="did you mean 'reset'") as raised:
        parse("rest")
    assert "\n" not in str(raised.value), "one line, not the whole help"


@pytest.mark.parametrize(
    ("line", "says"),
    [
        ("step 0 0 0.1 closed 50x", "step: MAX_STEPS must be a whole number, got '50x'"),
        ("step 0 zero 0.1 -1", "step: Y (m) must be a number, got 'zero'"),
        ("step 0 0 0.1 shut", "GRIPPER must be a number in -1..1 or one of open/opened/close/closed"),
        ("record", "usage: record start [CAMERA] | record stop"),
        ("skill fly bowl_1", "skills: pick, place, push, open, close, turn_on, turn_off"),
        ("skill place bowl_1", "usage: skill place OBJECT TARGET RELATION"),
        ("step 0 0 0.1 open 500 0", "TOLERANCE must be more than 0 and at most 0.5 m, got 0; leave it out"),
    ],
)
def test_debug_repl_names_what_was_wrong_in_one_line(line: str, says: str):
    with pytest.raises(UsageError) as raised:
        parse(line)
    assert says in str(raised.value) and "\n" not in str(raised.value)


def test_debug_repl_helps_with_one_command_and_completes_arguments():
    from faea.launcher.debug_commands import Completer, help_text

    assert "default 100" in help_text("step") and help_text("step").startswith("usage: step X Y Z GRIPPER")
    completer = Completer(cameras=["agentview", "robot0_eye_in_hand"], tasks=lambda: ["libero_goal/3", "libero_10/1"])
    assert completer.candidates("obs ", "") == ["agentview", "robot0_eye_in_hand"]
    assert completer.candidates("record start a", "a") == ["agentview"]
    assert completer.candidates("step 0 0 0.1 c", "c") == ["close", "closed"]
    assert completer.candidates("reset task=libero_g", "task=libero_g") == ["task=libero_goal/3"]
    assert completer.candidates("su", "su") == ["success"]
    assert completer.candidates("skill turn", "turn") == ["turn_on", "turn_off"]


def test_debug_help_keeps_its_columns_apart():
    from faea.launcher.debug_commands import COMMANDS, HELP, USAGE_WIDTH

    lines = HELP.splitlines()
    for command in COMMANDS.values():
        (line,) = [line for line in lines if line.endswith(command.summary)]
        assert line.index(command.summary) == 2 + USAGE_WIDTH and line[1 + USAGE_WIDTH] == " ", line
    assert "[orientation=R,P,Y]move" not in HELP


def test_debug_repl_drives_the_tools(tmp_path: Path):
    script = "reset\nstep 0.1 0.1 0.1 -1 5\nstep 1 2\nobs top\nobs top\nsuccess\nquit\n"
    process = _debug(tmp_path, "reach", "--view")
    out, err = process.communicate(script, timeout=120)
    assert process.returncode == 0, err
    assert len(re.findall(r"^view: http://127\.0\.0\.1:\d+/", err, re.M)) == 1, f"one view: line, got {err!r}"
    assert '"instruction": "move the hand to the goal"' in out
    assert '"steps": 5' in out and "usage: step X Y Z GRIPPER" in out
    assert '"success": false' in out
    (session,) = tmp_path.glob("debug-fake-reach-*")
    assert sorted(p.name for p in (session / "images").iterdir()) == ["obs-001.png", "obs-002.png"]
    assert (session / "meta.json").exists(), "the session's own files are beside the images"


def test_debug_with_the_skill_tier_runs_skills_by_name(tmp_path: Path):
    script = "reset\nskill pick mug\nskill open drawer\nquit\n"
    process = _debug(tmp_path, "pick-place", "--tools", "skills")
    out, err = process.communicate(script, timeout=120)
    assert process.returncode == 0, err
    picked, opened = _results(out)[1:]
    assert picked["skill"] == "pick" and picked["reason"] == "unknown_name" and "valid: cube" in picked["detail"]
    assert opened["skill"] == "open" and opened["reason"] == "no_such_fixture"


def _results(out: str) -> list[dict]:
    """The JSON results the REPL printed, in order."""
    found = []
    for line in out.splitlines():
        line = re.sub(r"^(faea> )+", "", line).strip()
        if line.startswith("{"):
            found.append(json.loads(line))
    return found


def _wait_for_calls(root: Path, count: int) -> None:
    """Until the session's log holds `count` calls: the next line sent is then the one running."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        logs = list(root.glob("*/tool_calls.jsonl"))
        if logs and len(logs[0].read_text().splitlines()) >= count:
            return
        time.sleep(0.05)
    raise AssertionError(f"the session did not log {count} calls in 60 s")


def test_debug_session_stays_in_step_after_ctrl_c_during_a_step(tmp_path: Path):
    process = _debug(tmp_path, "slow")  # every control step takes 20 ms: 300 steps take 6 s
    assert process.stdin is not None
    process.stdin.write("reset\nstep 0.25 0.25 0.3 -1 300\n")
    process.stdin.flush()
    _wait_for_calls(tmp_path, 1)
    time.sleep(1.5)  # a quarter of the step
    process.send_signal(signal.SIGINT)
    out, err = process.communicate("obs\nsuccess\nstep 0 0 0.1 -1 5\nreset\nquit\n", timeout=120)
    assert "(interrupted: the call is cancelled" in out, err
    assert "Traceback" not in out + err
    opening, obs, verdict, step, again = _results(out)
    (cancelled,) = obs["cancelled_calls"]
    assert cancelled["tool"] == "step" and 0 < cancelled["steps_run"] < 300, "the step stopped partway"
    assert cancelled["completed"] is False and cancelled["stopped_by"] == "cancel", "Ctrl-C cut it short"
    assert obs["t"] == cancelled["t"] == cancelled["steps_run"], "the state counts exactly the steps that ran"
    assert verdict["success"] is False and verdict["t"] == obs["t"], "check_success answers for itself"
    assert step["steps"] == 5 and step["t"] == obs["t"] + 5, "the next step gets its own reply"
    assert again["try"] == 2 and again["instruction"] == opening["instruction"]
    (session,) = tmp_path.glob("debug-fake-slow-*")
    calls = [json.loads(line) for line in (session / "tool_calls.jsonl").read_text().splitlines()]
    assert [c["tool"] for c in calls] == ["reset", "step", "get_obs", "check_success", "step", "reset"]
    assert calls[1].get("cancelled") is True and json.loads(calls[1]["result"])["steps"] == cancelled["steps_run"]


def test_debug_ctrl_c_on_a_hung_simulator_returns_at_once(tmp_path: Path):
    process = _debug(tmp_path, "hang")  # the fake 'hang' task never returns from step 3
    assert process.stdin is not None
    process.stdin.write("reset\nstep 0 0 0.1 0 10\n")
    process.stdin.flush()
    _wait_for_calls(tmp_path, 1)
    time.sleep(1)
    process.send_signal(signal.SIGINT)
    time.sleep(1)
    started = time.monotonic()
    out, err = process.communicate("reset\nquit\n", timeout=60)
    assert "(interrupted: the call is cancelled" in out, err
    assert time.monotonic() - started < 20, "a hung simulator is stopped a few seconds after the cancel"
    *_, again = _results(out)
    assert again["try"] == 2, "the next reset starts a fresh simulator"
    cancelled = again["cancelled_calls"][0]
    assert cancelled["tool"] == "step" and cancelled["completed"] is False
