"""`faea eval` with Python callables (the real command): a batch whose report, replays and audit agree,
compared with the scripted agent's batch; policies that cannot load or answer what the env cannot take."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import time
from pathlib import Path

from faea.launcher.run import API_KEY_VARIABLES
from tests.conftest import faea_command

ROOT = Path(__file__).parents[2]
POLICIES = "tests.launcher.eval_policies"


def faea(*args: str | Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """The real `faea` command, run from the repository root (where the test policies import from)."""
    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES}
    return subprocess.run(
        faea_command(*map(str, args)), capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT
    )


def rows_of(batch: Path) -> list[dict[str, str]]:
    with open(batch / "report" / "runs.csv") as f:
        return list(csv.DictReader(f))


def test_a_callable_over_two_benchmarks_writes_batches_whose_report_replays_and_audit_agree(tmp_path: Path):
    fake, metaworld = tmp_path / "fake", tmp_path / "metaworld"
    runs = [
        (fake, "fake", ["pick-place", "reach"], ["0", "1"], "fake", ["--max-episode-steps", "60"]),
        (metaworld, "metaworld", ["reach-v3"], ["3", "4"], "reach", []),
    ]
    for out, benchmark, tasks, seeds, policy, extra in runs:
        done = faea("eval", "--benchmark", benchmark, "--tasks", *tasks, "--seeds", *seeds, "--parallel", "2",
                    "--policy", f"{POLICIES}:{policy}", "--out", out, *extra)  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        manifest = json.loads((out / "batch.json").read_text())
        assert manifest["agent"] == "policy" and manifest["policy"] == f"{POLICIES}:{policy}"
        assert manifest["tasks"] == tasks and manifest["seeds"] == [int(s) for s in seeds]
    solved, steps = {}, {}
    for out in (fake, metaworld):
        for row in rows_of(out):
            folder = Path(row["folder"])
            meta = json.loads((folder / "meta.json").read_text())
            assert meta["finished"] and meta["agent"] == "policy" and row["agent"] == "policy"
            replay = faea("replay", folder, timeout=120) if meta["server_success"] else None
            if row["status"] == "solved":  # the report's success is a replay's, in a fresh simulator
                assert replay is not None and replay.returncode == 0, replay and replay.stderr
                assert json.loads(replay.stdout)["success_step"] == meta["steps"] == meta["rollout_steps"]
                assert (folder / "video.mp4").stat().st_size > 0 and (folder / "tool_calls.jsonl").exists()
            else:
                assert replay is None and not (folder / "episode.json").exists()
                assert row["stop_reason"] == "episode_limit" and meta["rollout_steps"] == 60
            solved[(row["task"], int(row["seed"]))] = row["status"] == "solved"
            steps.setdefault(row["task"], []).append(meta["steps"])
    assert solved == {
        ("pick-place", 0): True, ("pick-place", 1): True, ("reach", 0): False, ("reach", 1): False,
        ("reach-v3", 3): True, ("reach-v3", 4): True,
    }  # fmt: skip
    with open(fake / "report" / "summary.csv") as f:
        summary = {r["category"]: r for r in csv.DictReader(f)}
    with open(fake / "report" / "tasks.csv") as f:
        per_task = {r["task"]: r for r in csv.DictReader(f)}
    assert per_task["pick-place"]["solved"] == "2" and per_task["reach"]["success_rate"] == "0.0"
    assert float(per_task["pick-place"]["steps_to_success_median"]) == sum(steps["pick-place"]) / 2
    assert summary["all"]["solved"] == "2" and summary["all"]["runs"] == "4" and summary["all"]["failed"] == "2"
    audit = faea("audit", fake, metaworld)
    assert audit.returncode == 0 and audit.stdout.count("PASS") == 6, audit.stdout

    # Beside the scripted agent's batch on the same tasks and seeds, `faea report A B` reads both.
    scripted = tmp_path / "scripted"
    done = faea("batch", "--benchmark", "fake", "--tasks", "pick-place", "reach", "--seeds", "0", "1",
                "--agent", "scripted", "--parallel", "2", "--out", scripted)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    compared = faea("report", fake, scripted, "--out", tmp_path / "compared")
    assert compared.returncode == 0, compared.stderr
    table = (tmp_path / "compared" / "comparison.md").read_text()
    assert "policy" in table and "scripted" in table and "2/4" in table and "4/4" in table, table


def test_a_policy_that_cannot_load_stops_eval_before_anything_is_written(tmp_path: Path):
    done = faea("eval", "--benchmark", "fake", "--tasks", "pick-place", "--policy", f"{POLICIES}:nope",
                "--out", tmp_path / "out")  # fmt: skip
    assert done.returncode == 2 and not (tmp_path / "out").exists()
    assert f"{POLICIES} has no callable 'nope'" in done.stderr and "fake, reach, wrong_size" in done.stderr
    done = faea("eval", "--benchmark", "fake", "--policy", "no_such_module:act", "--out", tmp_path / "out")
    assert done.returncode == 2 and "cannot import 'no_such_module'" in done.stderr
    done = faea("eval", "--benchmark", "fake", "--policy", "act", "--out", tmp_path / "out")
    assert done.returncode == 2 and "neither a folder nor module:function" in done.stderr


def test_an_action_the_env_cannot_take_fails_the_rollout_with_what_it_takes(tmp_path: Path):
    done = faea("eval", "--benchmark", "fake", "--tasks", "pick-place", "--seeds", "0", "1", "--parallel", "1",
                "--policy", f"{POLICIES}:wrong_size", "--out", tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr  # one broken rollout does not stop the evaluation
    rows = rows_of(tmp_path)
    assert [r["status"] for r in rows] == ["errored", "errored"]
    reason = json.loads((Path(rows[0]["folder"]) / "meta.json").read_text())["stop_reason"]
    assert "returned 3 numbers" in reason and "7 numbers here, [x, y, z, roll, pitch, yaw, gripper]" in reason
    assert "{'target': [x, y, z], 'gripper': g, 'orientation': [roll, pitch, yaw]}" in reason


def test_ctrl_c_keeps_what_the_rollouts_wrote_and_the_same_command_resumes(tmp_path: Path):
    command = faea_command("eval", "--benchmark", "fake", "--tasks", "reach", "--seeds", "0", "1", "2",
                           "--parallel", "2", "--policy", f"{POLICIES}:fake", "--no-video", "--out", str(tmp_path))  # fmt: skip
    running = subprocess.Popen(
        command,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONFAULTHANDLER": "1"},  # a hang below prints every thread's stack
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as a terminal's Ctrl-C reaches it
    )
    deadline = time.monotonic() + 120
    while not any(json.loads(p.read_text()).get("finished") for p in tmp_path.glob("fake/reach/seed-*/meta.json")):
        assert running.poll() is None and time.monotonic() < deadline, "no rollout finished"
        time.sleep(0.2)
    running.send_signal(signal.SIGINT)  # while the next rollouts step (the fake's reach: 400 steps each)
    try:
        _, stderr = running.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        running.send_signal(signal.SIGABRT)  # faulthandler: where each thread waits
        _, stderr = running.communicate(timeout=30)
        raise AssertionError(f"Ctrl-C did not stop faea eval within 120 s:\n{stderr}") from None
    assert running.returncode == 130 and "stopping: the runs in progress are saved" in stderr, stderr
    metas = {p.parent.name: json.loads(p.read_text()) for p in tmp_path.glob("fake/reach/seed-*/meta.json")}
    stopped = [m for m in metas.values() if not m["finished"]]
    assert stopped and all(m["stop_reason"] == "interrupted" for m in stopped)
    finished = sorted(name for name, m in metas.items() if m["finished"])
    done = faea("eval", "--benchmark", "fake", "--tasks", "reach", "--seeds", "0", "1", "2", "--parallel", "2",
                "--policy", f"{POLICIES}:fake", "--no-video", "--out", tmp_path)  # fmt: skip
    assert done.returncode == 0 and done.stderr.count(" skip ") == len(finished), done.stderr
    assert [r["status"] for r in rows_of(tmp_path)] == ["failed"] * 3  # every seed ran to its episode limit
    assert len(list(tmp_path.glob("fake/reach/seed-*.interrupted-*"))) == len(stopped), "set aside, not lost"
