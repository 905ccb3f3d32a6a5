"""Start-up errors name what was wrong and list the valid choices."""

from __future__ import annotations

import json
import subprocess

from tests.conftest import faea_command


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
