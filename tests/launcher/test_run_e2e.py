"""End to end, offline: the real Claude Code CLI (bundled with claude-agent-sdk) runs through `faea
run`'s code path with our server attached, against a local fake Messages API whose "model" is a
scripted policy. The only mock is the model itself, which cannot run here."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from faea.agent_config import AgentSettings
from faea.launcher.offline.messages import FakeMessagesAPI, RecordingProxy, ScriptedModel, offline_env
from faea.launcher.run import RunRequest, run_task
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.server.worker.pool import WorkerPool

pytestmark = pytest.mark.anyio
TASK = "pick-place-v3"


async def run_offline(
    tmp_path: Path, scenario: str, workers: WorkerPool | None = None, **settings
) -> tuple[dict, ScriptedModel, FakeMessagesAPI, RecordingProxy, Path]:
    model = ScriptedModel("metaworld", TASK, scenario)
    folder = tmp_path / "task"
    settings.setdefault("model", "scripted-fake")
    with FakeMessagesAPI(model) as api, RecordingProxy() as proxy:
        env = offline_env(tmp_path / "home", api, proxy)
        request = RunRequest("metaworld", TASK, agent="claude", settings=AgentSettings(env=env, **settings))
        meta = await run_task(request, folder, on_notice=lambda _: None, workers=workers)
    return meta, model, api, proxy, folder


def leftover_processes(folder: Path) -> list[str]:
    done = subprocess.run(["pgrep", "-af", "--", str(folder)], capture_output=True, text=True)
    return [line for line in done.stdout.splitlines() if "pgrep" not in line]


def tool_calls(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "tool_calls.jsonl").read_text().splitlines()]


async def test_claude_code_solves_a_metaworld_task_offline(tmp_path: Path):
    meta, model, api, proxy, folder = await run_offline(tmp_path, "solve")
    assert meta["success"] and meta["server_success"] and meta["replay_success"]
    assert meta["agent"] == "claude" and meta["stop_reason"] == "finished" and meta["finished"]
    assert meta["num_tries"] == 1 and meta["turns"] == len(model.tool_uses) + 1
    assert meta["input_tokens"] > 0 and meta["output_tokens"] > 0 and meta["cost_usd"] > 0
    on_disk = json.loads((folder / "meta.json").read_text())
    assert on_disk == meta
    assert meta["audit"]["passed"] is True and meta["audit"]["counts"]["tool_calls"] == meta["server_tool_calls"]
    assert meta["safety_violations"] == 0 and meta["coding_tools"] is False
    assert meta["model"] == meta["model_requested"] == "scripted-fake" and meta["models_used"] == ["scripted-fake"]
    assert (await replay(load_episode(folder / "episode.json")))["success"], "an independent replay confirms it"
    assert (folder / "video.mp4").stat().st_size > 0 and (folder / "prompt.md").read_text().count(
        "pick up the puck"
    ) == 1
    # every tool call is in both logs: the SDK hooks' and the server's
    calls = [c for c in tool_calls(folder) if c["event"] == "call"]
    results = [c for c in tool_calls(folder) if c["event"] == "result"]
    assert (
        [c["tool_use_id"] for c in calls] == [u["id"] for u in model.tool_uses] == [r["tool_use_id"] for r in results]
    )
    server_log = (folder / "server" / "tool_calls.jsonl").read_text().splitlines()
    assert len(server_log) == len(model.tool_uses) == meta["tool_calls"] == meta["server_tool_calls"]
    transcript = [json.loads(x)["type"] for x in (folder / "transcript.jsonl").read_text().splitlines()]
    assert "ResultMessage" in transcript and transcript.count("AssistantMessage") >= len(model.tool_uses)
    # beside the SDK's messages, the transcript every host leaves: the same tool calls, one turn per reply
    normalized = [json.loads(x) for x in (folder / "transcript.normalized.jsonl").read_text().splitlines()]
    assert [r["id"] for r in normalized if r["kind"] == "tool_call"] == [u["id"] for u in model.tool_uses]
    assert max(r.get("turn", 0) for r in normalized) == meta["turns"] and normalized[-1]["kind"] == "result"
    assert meta["host_version"] and meta["host_error"] is None
    # nothing left the machine, and nothing is left running
    assert set(api.paths) == {"POST /v1/messages?beta=true"}
    assert proxy.attempts == []
    assert leftover_processes(folder) == []


async def test_claude_in_a_batch_keeps_its_stdio_server_and_replays_on_the_warm_pool(tmp_path: Path):
    pool = WorkerPool(1)
    try:
        meta, model, _, _, folder = await run_offline(tmp_path, "solve", workers=pool)
        assert meta["success"] and meta["replay_success"] and meta["agent"] == "claude"
        assert len(pool.workers) == 1 and pool.seconds.get("Replay", 0) > 0, "the replay ran on the pool"
        assert meta["server_tool_calls"] == len(model.tool_uses), "Claude's tools came from its own faea serve"
        assert (folder / "video.mp4").stat().st_size > 0
    finally:
        await pool.close()
    assert leftover_processes(folder) == []


async def test_a_tool_error_reaches_the_model_and_the_run_continues(tmp_path: Path):
    meta, model, _, _, folder = await run_offline(tmp_path, "bad_step_first")
    assert len(model.errors_seen) == 1 and "a list of exactly 3 numbers" in model.errors_seen[0]
    assert meta["tool_errors"] == 1 and meta["success"]
    assert [c["event"] for c in tool_calls(folder)].count("error") == 1


async def test_the_turn_limit_stops_the_run_cleanly(tmp_path: Path):
    meta, model, _, _, folder = await run_offline(tmp_path, "wander", max_turns=4)
    assert meta["stop_reason"] == "turn_limit" and meta["finished"] and not meta["success"]
    assert len(model.tool_uses) <= 4
    assert json.loads((folder / "meta.json").read_text())["stop_reason"] == "turn_limit"
    assert leftover_processes(folder) == []


async def test_the_time_limit_stops_the_run_cleanly(tmp_path: Path):
    meta, _, _, _, folder = await run_offline(tmp_path, "slow", time_limit_s=3.0)
    assert meta["stop_reason"] == "time_limit" and meta["finished"] and not meta["success"]
    assert json.loads((folder / "meta.json").read_text())["stop_reason"] == "time_limit"
    assert leftover_processes(folder) == []


def test_claude_code_cli_with_the_written_mcp_config(tmp_path: Path):
    """The config `faea mcp-config` writes, given to the real `claude` CLI as a user would."""
    import claude_agent_sdk

    from faea.agent_config import allowed_tool_names, mcp_config

    cli = Path(claude_agent_sdk.__file__).parent / "_bundled" / "claude"
    config = mcp_config("fake", "pick-place", session_dir=tmp_path / "session")
    (tmp_path / "cfg.json").write_text(json.dumps(config))
    model = ScriptedModel("fake", "pick-place")
    with FakeMessagesAPI(model) as api, RecordingProxy() as proxy:
        env = {
            **{k: v for k, v in os.environ.items() if not k.startswith("ANTHROPIC")},
            **offline_env(tmp_path / "home", api, proxy),
        }
        done = subprocess.run(
            [
                str(cli),
                "-p",
                "Solve the task with the sim tools.",
                "--mcp-config",
                str(tmp_path / "cfg.json"),
                "--strict-mcp-config",
                "--allowedTools",
                ",".join(allowed_tool_names()),
                "--tools",
                "",
                "--setting-sources",
                "",
                "--output-format",
                "stream-json",
                "--verbose",
            ],
            capture_output=True,
            text=True,
            timeout=180,
            env=env,
            stdin=subprocess.DEVNULL,
            cwd=tmp_path,
        )
    assert done.returncode == 0, done.stderr[-2000:]
    final = json.loads(done.stdout.strip().splitlines()[-1])
    assert final["type"] == "result" and final["result"] == "The task is solved."
    assert json.loads((tmp_path / "session" / "meta.json").read_text())["success"]
    assert proxy.attempts == [] and set(api.paths) == {"POST /v1/messages?beta=true"}


async def test_a_server_that_fails_to_start_stops_the_run_clearly(tmp_path: Path):
    folder = tmp_path / "task"
    (folder / "server").mkdir(parents=True)
    (folder / "server" / "meta.json").write_text('{"earlier": true}')  # `faea serve` refuses to overwrite it
    model = ScriptedModel("metaworld", TASK)
    with FakeMessagesAPI(model) as api, RecordingProxy() as proxy:
        request = RunRequest(
            "metaworld",
            TASK,
            agent="claude",
            settings=AgentSettings(model="scripted-fake", env=offline_env(tmp_path / "home", api, proxy)),
        )
        meta = await run_task(request, folder, on_notice=lambda _: None)
    assert meta["stop_reason"].startswith("server_failed_to_start (failed") and not meta["success"]
    assert model.tool_uses == [], "the model was never asked to act without its tools"
    assert (folder / "server" / "meta.json").read_text() == '{"earlier": true}'
    assert leftover_processes(folder) == []


async def test_the_budget_limit_stops_the_run_cleanly(tmp_path: Path):
    # Each fake reply costs about $0.0006 at the list price of its usage: a $0.002 budget lasts a few turns.
    meta, model, _, _, folder = await run_offline(tmp_path, "wander", max_budget_usd=0.002, max_turns=50)
    assert meta["stop_reason"] == "budget_limit" and meta["finished"] and not meta["success"]
    assert meta["limits"]["max_budget_usd"] == 0.002 and meta["cost_usd"] >= 0.002
    assert 1 <= len(model.tool_uses) < 50, "stopped by the budget, long before the turn limit"
    on_disk = json.loads((folder / "meta.json").read_text())
    assert on_disk["stop_reason"] == "budget_limit" and on_disk["finished"]
    assert leftover_processes(folder) == []


async def test_without_a_pinned_model_the_cli_chooses_and_meta_records_its_choice(tmp_path: Path):
    meta, model, *_ = await run_offline(tmp_path, "solve", model=None)
    asked = {body["model"] for body in model.requests}
    assert meta["success"] and meta["model_requested"] is None
    assert len(asked) == 1 and meta["model"] in asked and meta["model"], "the model the CLI used, as it reports it"
