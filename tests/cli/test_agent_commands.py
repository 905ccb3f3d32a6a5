"""The launcher's commands as a user runs them: `faea run`, `faea batch`, `faea mcp-config`, `faea debug`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from faea.launcher.run import API_KEY_VARIABLES
from tests.conftest import faea_command
from tests.server.video_probe import probe


def faea(*args: str, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES}
    return subprocess.run(
        faea_command(*args),
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        stdin=subprocess.DEVNULL,
        **kwargs,
    )


def test_run_without_an_api_key_falls_back_to_the_scripted_agent(tmp_path: Path):
    done = faea("run", "--benchmark", "fake", "--task", "pick-place", "--out", str(tmp_path / "new" / "root"))
    assert done.returncode == 0, done.stderr
    assert "no API key configured" in done.stderr and "running the scripted agent" in done.stderr
    folder = tmp_path / "new" / "root" / "fake" / "pick-place" / "seed-0"
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["agent"] == "scripted" and meta["success"] and meta["replay_success"] and meta["finished"]
    assert probe(folder / "video.mp4")["codec"] == "h264"
    assert (folder / "prompt.md").exists() and (folder / "server" / "tool_calls.jsonl").exists()
    assert (folder / "tool_calls.jsonl").read_text() == (folder / "server" / "tool_calls.jsonl").read_text()
    again = faea("run", "--benchmark", "fake", "--task", "pick-place", "--out", str(tmp_path / "new" / "root"))
    assert again.returncode == 0 and (folder.parent / "seed-0.run-2" / "meta.json").exists()
    assert json.loads((folder / "meta.json").read_text()) == meta, "an earlier run is never overwritten"


def test_run_rejects_bad_input_clearly(tmp_path: Path):
    unknown = faea("run", "--benchmark", "fake", "--task", "stack", "--out", str(tmp_path))
    assert unknown.returncode == 2 and "valid tasks: pick-place, reach" in unknown.stderr
    prompt = faea("run", "--benchmark", "fake", "--task", "reach", "--prompt", "fancy")
    assert prompt.returncode == 2 and "choose from 'baseline', 'coaching', 'pilot'" in prompt.stderr
    (tmp_path / "file").write_text("x")
    out = faea("run", "--benchmark", "fake", "--task", "reach", "--out", str(tmp_path / "file"))
    assert out.returncode != 0 and "is a file, not a folder" in out.stderr


def test_a_task_whose_simulator_cannot_start_fails_clearly(tmp_path: Path):
    done = faea("run", "--benchmark", "fake", "--task", "fail-start", "--out", str(tmp_path))
    assert done.returncode == 1 and "the simulator failed to start" in done.stderr
    meta = json.loads((tmp_path / "fake" / "fail-start" / "seed-0" / "meta.json").read_text())
    assert not meta["success"] and meta["finished"] and "cannot build its scene" in meta["stop_reason"]
    assert meta["tool_errors"] >= 1, "the scripted agent reports what really happened"


@pytest.mark.parametrize(
    ("task", "options", "why"),
    [
        # The simulator segfaults on the third control step: the run ends, saying so.
        ("crash", [], "the simulator process was killed by SIGSEGV during step"),
        # Five control steps per try cannot carry the cube: every try runs out, and the run says that.
        ("pick-place", ["--max-episode-steps", "5"], "tries_exhausted: episode limit reached"),
    ],
)
def test_a_scripted_run_that_fails_says_why(tmp_path: Path, task: str, options: list[str], why: str):
    done = faea("run", "--benchmark", "fake", "--task", task, "--agent", "scripted", *options, "--out", str(tmp_path))
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr and "faea: the task was not solved (" in done.stderr
    folder = tmp_path / "fake" / task / "seed-0"
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["finished"] and not meta["success"] and not meta["server_success"]
    assert why in meta["stop_reason"] and json.loads(done.stdout)["stop_reason"] == meta["stop_reason"]
    assert meta["replay_success"] is None and not (folder / "episode.json").exists()
    server = json.loads((folder / "server" / "meta.json").read_text())
    assert meta["num_tries"] == server["num_tries"] >= 1 and meta["tool_calls"] == server["tool_calls"]
    assert meta["simulator_crashes"] == (1 if task == "crash" else 0)
    assert meta["tool_errors"] == (2 if task == "crash" else 0)  # the step that crashed, the check after it


def _first_reset(folder: Path) -> dict:
    """The result of the run's first reset, as the server logged it."""
    calls = [json.loads(line) for line in (folder / "server" / "tool_calls.jsonl").read_text().splitlines()]
    return json.loads(next(c for c in calls if c["tool"] == "reset")["result"])


def test_the_pilot_prompt_caps_the_server_at_10_tries(tmp_path: Path):
    for prompt in ("pilot", "baseline"):
        done = faea(
            "run", "--benchmark", "fake", "--task", "reach", "--prompt", prompt, "--out", str(tmp_path / prompt)
        )
        assert done.returncode == 0, done.stderr
    pilot, baseline = (tmp_path / p / "fake" / "reach" / "seed-0" for p in ("pilot", "baseline"))
    # The server itself counts the tries down: it was started with --max-tries 10.
    assert _first_reset(pilot)["tries_left"] == 9 and _first_reset(baseline)["tries_left"] is None
    meta = json.loads((pilot / "meta.json").read_text())
    assert meta["prompt"] == "pilot" and meta["max_tries"] == meta["limits"]["max_tries"] == 10
    assert "You have at most 10 tries (resets); the server refuses more." in (pilot / "prompt.md").read_text()


def test_batch_runs_resumes_and_summarizes(tmp_path: Path):
    args = [
        "batch",
        "--benchmark",
        "fake",
        "--tasks",
        "pick-*",
        "reach",
        "--seeds",
        "0",
        "1",
        "--parallel",
        "2",
        "--out",
        str(tmp_path),
    ]
    first = faea(*args)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count(" ok ") == 4 and "4/4" in first.stderr
    assert "<" in first.stderr and ("run/s" in first.stderr or "s/run" in first.stderr), "elapsed and ETA per line"
    rows = (tmp_path / "report" / "summary.csv").read_text().splitlines()
    assert rows[0].startswith("category,runs,tasks,seeds,solved,failed,errored,unfinished,success_rate")
    assert rows[1].startswith("fake,4,2,2,4,0,0,0,1.0") and rows[-1].startswith("all,4,2,2,4,0,0,0,1.0")
    assert "| category | runs | tasks | seeds | solved |" in (tmp_path / "report" / "report.md").read_text()
    assert len((tmp_path / "report" / "runs.csv").read_text().splitlines()) == 5
    manifest = json.loads((tmp_path / "batch.json").read_text())
    assert manifest["tasks"] == ["pick-place", "reach"] and manifest["seeds"] == [0, 1]
    stamp = (tmp_path / "fake" / "reach" / "seed-1" / "meta.json").stat().st_mtime
    second = faea(*args)
    assert second.returncode == 0 and second.stderr.count(" skip ") == 4
    assert (tmp_path / "fake" / "reach" / "seed-1" / "meta.json").stat().st_mtime == stamp


def test_batch_interrupted_by_ctrl_c_keeps_results_and_resumes(tmp_path: Path):
    seeds = 20
    args = [
        "batch",
        "--benchmark",
        "fake",
        "--tasks",
        "pick-place",
        "--seeds",
        *[str(seed) for seed in range(seeds)],  # enough that a loaded machine cannot finish before the signal
        "--parallel",
        "1",
        "--out",
        str(tmp_path),
    ]
    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES}
    process = subprocess.Popen(
        faea_command(*args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        stdin=subprocess.DEVNULL,
    )
    first = tmp_path / "fake" / "pick-place" / "seed-0" / "meta.json"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (first.exists() and json.loads(first.read_text())["finished"]):
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and "Run the same command again to resume" in stderr
    kept = json.loads(first.read_text())
    assert kept["finished"] and kept["success"]
    resumed = faea(*args)
    assert resumed.returncode == 0, resumed.stderr
    assert " skip pick-place seed 0" in resumed.stderr
    assert json.loads(first.read_text()) == kept
    assert all(
        json.loads((tmp_path / "fake" / "pick-place" / f"seed-{s}" / "meta.json").read_text())["finished"]
        for s in range(seeds)
    )


def test_batch_selection_errors_list_the_choices(tmp_path: Path):
    done = faea("batch", "--benchmark", "metaworld", "--tasks", "impossible", "--out", str(tmp_path))
    assert done.returncode == 2 and "easy, hard, medium, very_hard" in done.stderr


def test_mcp_config_starts_a_working_server(tmp_path: Path):
    done = faea("mcp-config", "--benchmark", "fake", "--task", "reach", "-o", str(tmp_path / "cfg.json"))
    assert done.returncode == 0 and "claude --mcp-config" in done.stderr
    server = json.loads((tmp_path / "cfg.json").read_text())["mcpServers"]["sim"]
    assert server["type"] == "stdio" and server["args"][-6:] == ["--task", "reach", "--seed", "0", "--agent", "claude"]
    assert Path(server["command"]).exists()
