"""Start-up errors name what was wrong and list the valid choices."""

from __future__ import annotations

import json
import subprocess

import httpx2
import pytest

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
