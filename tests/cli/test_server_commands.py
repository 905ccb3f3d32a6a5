"""The simulator side of the command line as a user runs it: start-up errors, `check`, `solve`."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import httpx2
import pytest

from tests.conftest import faea_command, import_or_skip
from tests.server.video_probe import probe


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(faea_command(*args), capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


def test_unknown_benchmark_lists_valid_ones():
    done = run("serve", "--benchmark", "robocasa", "--task", "x")
    assert done.returncode == 2
    assert "unknown benchmark 'robocasa'" in done.stderr and "fake" in done.stderr and "metaworld" in done.stderr


def test_unknown_task_lists_valid_ones():
    done = run("serve", "--benchmark", "metaworld", "--task", "pick-place-v9")
    assert done.returncode == 2
    assert "unknown task 'pick-place-v9'" in done.stderr and "pick-place-v3" in done.stderr
    assert done.stdout == ""  # stdout is the MCP channel: nothing may be printed there


def test_tasks_lists_the_catalogue():
    done = run("tasks", "--benchmark", "metaworld", "--json")
    tasks = json.loads(done.stdout)
    assert len(tasks) == 50 and {"id", "instruction", "suite", "needs", "scripted"} == set(tasks[0])
    assert {t["suite"] for t in tasks} == {"easy", "medium", "hard", "very_hard"}


def test_session_dir_refuses_to_overwrite_a_session(tmp_path):
    (tmp_path / "meta.json").write_text("{}")
    done = run("serve", "--benchmark", "fake", "--task", "reach", "--session-dir", str(tmp_path))
    assert done.returncode == 2 and "already holds" in done.stderr
    assert (tmp_path / "meta.json").read_text() == "{}"


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--max-sessions", "0"),
        ("--idle-timeout", "0"),
        ("--idle-timeout", "nan"),
        ("--step-timeout", "inf"),
        ("--port", "70000"),
        ("--max-tries", "-1"),
    ],
)
def test_bad_numbers_are_refused_before_serving(option: str, value: str):
    done = run("serve", "--benchmark", "fake", "--task", "reach", "--transport", "http", option, value)
    assert done.returncode == 2 and option in done.stderr and "serving" not in done.stderr
    assert "Traceback" not in done.stderr


def test_port_0_prints_the_port_it_got(tmp_path):
    from tests.server.http_server import serve_http

    with serve_http(tmp_path) as served:
        assert served.port > 0 and f":{served.port}/mcp" in served.stderr()
        assert httpx2.get(served.url, timeout=10).status_code in (400, 405, 406)


def test_check_reports_each_task_and_ends_with_a_count():
    done = run("check", "--benchmark", "fake", "--quiet")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["fake/pick-place: ok", "fake/reach: ok", "2 ok, 0 failed, 0 skipped"]


def test_check_fails_a_broken_task_goes_on_and_says_why():
    # The fault tasks: a simulator that diverges mid-check, one that cannot be built, one whose state
    # carries 8 MB (quoted short); the check carries on through each and exits 1.
    tasks = ["unstable", "fail-start", "flood", "reach"]
    done = run("check", "--benchmark", "fake", *[f"--task={t}" for t in tasks], "--quiet")
    assert done.returncode == 1, done.stderr
    lines = done.stdout.splitlines()
    assert [line.split(":")[0] for line in lines[:-1]] == [f"fake/{t}" for t in tasks]
    assert "FAIL: the simulator failed during the check: physics diverged" in lines[0]
    assert "FAIL: the simulator could not be built: the fake 'fail-start' task cannot build its scene" in lines[1]
    assert "FAIL: state field 'payload' is not a number" in lines[2] and len(lines[2]) < 300
    assert lines[3] == "fake/reach: ok" and lines[-1] == "1 ok, 3 failed, 0 skipped"
    assert "Traceback" not in done.stderr


def test_check_skips_what_cannot_run_here_and_refuses_unknown_names(tmp_path):
    import_or_skip("mani_skill", "ManiSkill (faea[maniskill]) is not installed")
    missing_pack = subprocess.run(
        faea_command("check", "--benchmark", "maniskill", "--task", "PickSingleYCB-v1", "--quiet"),
        capture_output=True,
        text=True,
        timeout=180,
        stdin=subprocess.DEVNULL,
        env={**os.environ, "MS_ASSET_DIR": str(tmp_path)},  # no asset pack there
    )
    assert missing_pack.returncode == 0, missing_pack.stderr
    first, last = missing_pack.stdout.splitlines()
    assert first.startswith("maniskill/PickSingleYCB-v1: skipped, unavailable here: ") and "ycb" in first
    assert last == "0 ok, 0 failed, 1 skipped"
    unknown = run("check", "--benchmark", "robocasa")
    assert unknown.returncode == 2 and "unknown benchmark 'robocasa'" in unknown.stderr
    unknown = run("check", "--benchmark", "fake", "--task", "stack")
    assert unknown.returncode == 2 and "valid tasks: pick-place, reach" in unknown.stderr


def test_solve_runs_the_scripted_agent_and_writes_its_session(tmp_path):
    done = run("solve", "--benchmark", "fake", "--task", "pick-place", "--seed", "3", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["success"] and report["stop_reason"] == "solved" and report["tool_errors"] == 0
    folder = tmp_path / "fake" / "pick-place" / "seed-3"  # where `faea run` puts a run (docs/layouts.md)
    assert report["output_dir"] == str(folder) and f"results in {folder}" in done.stderr
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["success"] and meta["agent"] == "scripted" and meta["seed"] == 3 and meta["num_tries"] == 1
    assert meta["tool_calls"] == report["tool_calls"] == len((folder / "tool_calls.jsonl").read_text().splitlines())
    assert meta["videos"] == ["videos/try-1-t0.mp4"] and probe(folder / meta["videos"][0])["codec"] == "h264"
    replayed = run("replay", str(folder))
    assert replayed.returncode == 0 and json.loads(replayed.stdout)["success"], replayed.stderr
    again = run(
        "solve", "--benchmark", "fake", "--task", "pick-place", "--seed", "3", "--no-video", "--out", str(tmp_path)
    )
    assert json.loads(again.stdout)["output_dir"] == str(folder.with_name("seed-3.run-2")), "a re-run, not a seed range"


def test_solve_exits_1_with_the_reason_when_the_task_is_not_solved(tmp_path):
    done = run("solve", "--benchmark", "fake", "--task", "unstable", "--no-video", "--out", str(tmp_path))
    assert done.returncode == 1 and "Traceback" not in done.stderr
    report = json.loads(done.stdout)
    assert not report["success"] and "physics diverged" in report["stop_reason"]
    folder = Path(report["output_dir"])
    meta = json.loads((folder / "meta.json").read_text())
    assert not meta["success"] and meta["videos"] == [] and not (folder / "episode.json").exists()
    assert meta["tries"][0]["outcome"] == "spoiled", "the try the simulator lost is kept, and says so"
