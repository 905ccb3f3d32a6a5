"""End to end, offline: the real Codex CLI and Gemini CLI (the project's pinned installs) run through
`faea run`'s code path with our server attached, against a local fake of each one's model API that
speaks its wire format, streamed as it streams (`faea.launcher.offline.responses`, `.gemini`). Each CLI runs under
strace: every address it or its children connect or send to is read back, and none is off the machine.
The only mock is the model, which cannot run here."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from faea.agent_config import SIM_TOOLS, AgentSettings
from faea.launcher.offline.hosts import (
    FAKES,
    MODEL_PATHS,
    clean_environ,
    host_env,
    leftover_processes,
    run_offline,
)
from faea.launcher.offline.messages import NOT_FOUND, GoalModel, RecordingProxy, ScriptedModel
from faea.launcher.offline.network import TRACED, off_machine
from faea.launcher.run import RunRequest
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.server.worker.pool import WorkerPool
from tests.conftest import faea_command

pytestmark = pytest.mark.anyio
HOSTS = ["codex", "gemini"]
VERSIONS = {"codex": "0.169.0", "gemini": "0.61.0"}  # tools/hosts/package.json
HOST_TOOLS = {
    "codex": {"list_mcp_resources", "list_mcp_resource_templates", "read_mcp_resource", "request_user_input"},
    "gemini": set(),
}
SHELLS = {"codex": "exec_command", "gemini": "run_shell_command"}  # what --coding-tools adds


def settings(**changes) -> AgentSettings:
    return AgentSettings(model="fake-model", **changes)


@pytest.mark.parametrize("host", HOSTS)
async def test_the_host_solves_metaworld_pick_place_offline_and_sends_nothing_off_the_machine(
    host: str, tmp_path: Path
):
    # bad_step_first: the first step is malformed, so a tool error must reach the model, which goes on to solve.
    model = ScriptedModel("metaworld", "pick-place-v3", "bad_step_first")
    run = await run_offline(host, model, tmp_path, RunRequest("metaworld", "pick-place-v3", settings=settings()))
    meta, folder = run.meta, run.folder
    assert meta["success"] and meta["server_success"] and meta["replay_success"] and meta["finished"]
    assert (await replay(load_episode(folder / "episode.json")))["success"], "an independent replay confirms it"
    assert (folder / "video.mp4").stat().st_size > 0
    assert meta["agent"] == host and meta["stop_reason"] == "finished" and meta["host_error"] is None
    assert meta["host_version"] == VERSIONS[host]
    assert meta["model_requested"] == meta["model"] == "fake-model" and meta["models_used"] == ["fake-model"]
    assert meta["input_tokens"] == 100 * meta["turns"] and meta["output_tokens"] == 20 * meta["turns"]
    assert meta["cost_usd"] is None and meta["cost_reported"] is False
    assert meta["limits"]["unenforced"] == ["max_budget_usd"] and meta["coding_tools"] is False
    assert meta["audit"]["passed"] is True and meta["audit"]["counts"]["coding_tool_uses"] == 0
    # The model saw the tool error, in the host's words (Gemini checks arguments against the schema itself).
    (error,) = model.errors_seen
    assert ("a list of exactly 3 numbers" if host == "codex" else "must NOT have fewer than 3 items") in error
    # One turn per model reply; every tool call in the normalized transcript, the launcher's log and the server's.
    normalized = run.normalized()
    calls = [r for r in normalized if r["kind"] == "tool_call"]
    assert meta["turns"] == len(run.api.bodies) == len(model.tool_uses) + 1 == max(r.get("turn", 0) for r in normalized)
    assert meta["tool_calls"] == len(calls) == len(model.tool_uses) and meta["tool_errors"] == 1
    assert [c["tool"] for c in calls] == [u["name"].removeprefix("mcp__sim__") for u in model.tool_uses]
    assert all(c["server"] == "sim" for c in calls) and normalized[-1] == {
        "kind": "result",
        "text": "The task is solved.",
    }
    reached = len(calls) - (host == "gemini")  # Gemini refused the malformed step before sending it
    assert len(run.server_calls()) == reached == meta["server_tool_calls"]
    logged = [json.loads(line) for line in (folder / "tool_calls.jsonl").read_text().splitlines()]
    assert [r["tool_use_id"] for r in logged if r["event"] == "call"] == [c["id"] for c in calls]
    assert [r["event"] for r in logged].count("error") == 1
    # No coding tools: besides ours, only the host's readers of our resources (and Codex's question to the user).
    offered = {t["name"] for t in model.requests[0]["tools"]} - {f"mcp__sim__{t}" for t in SIM_TOOLS}
    assert offered <= HOST_TOOLS[host], offered
    # The host's own record beside the normalized one.
    assert (folder / "transcript.jsonl").stat().st_size > 0
    assert (
        (folder / "codex_rollout.jsonl").exists() if host == "codex" else (folder / "gemini_home" / ".gemini").is_dir()
    )
    # Nothing left the machine, and nothing is left running.
    assert set(run.api.paths) == MODEL_PATHS[host]
    assert run.off_machine == []
    assert leftover_processes(folder) == []


async def test_each_host_solves_a_libero_goal_with_the_skill_tier(tmp_path: Path):
    # One warm pool for both replays, as a batch has: the second reuses the first's LIBERO simulator.
    pool = WorkerPool(1)
    try:
        for host in HOSTS:
            model = GoalModel("skills")
            request = RunRequest("libero", "libero_goal/0", 4, settings=settings(tools="skills"))
            run = await run_offline(host, model, tmp_path / host, request, workers=pool)
            # replay_success: the episode replayed in a fresh (or proven-fresh) simulator (`faea.launcher.run.verify`).
            assert run.meta["success"] and run.meta["replay_success"], (host, run.meta.get("stop_reason"))
            used = [u["name"] for u in model.tool_uses]
            assert used == ["mcp__sim__reset", "mcp__sim__open", "mcp__sim__check_success"], host
            offered = {t["name"] for t in model.requests[0]["tools"]}
            assert {"mcp__sim__pick", "mcp__sim__open", "mcp__sim__step"} <= offered, "the skill tier, through the host"
            assert run.off_machine == [] and leftover_processes(run.folder) == [], host
        assert pool.reused == 1, "the second replay took the first's simulator, reset"
    finally:
        await pool.close()


@pytest.mark.parametrize("host", HOSTS)
async def test_the_turn_limit_stops_the_host_cleanly_and_coding_tools_offer_its_shell(host: str, tmp_path: Path):
    model = ScriptedModel("fake", "pick-place", "wander")
    request = RunRequest("fake", "pick-place", settings=settings(max_turns=4, coding_tools=True))
    run = await run_offline(host, model, tmp_path, request, traced=False)
    assert SHELLS[host] in {t["name"] for t in model.requests[0]["tools"]}, "--coding-tools offers the host's shell"
    assert run.meta["stop_reason"] == "turn_limit" and run.meta["finished"] and not run.meta["success"]
    assert run.meta["turns"] == 4 and len(run.server_calls()) <= 5
    assert json.loads((run.folder / "server" / "meta.json").read_text())["num_tries"] == 1, "the server wrote its files"
    assert leftover_processes(run.folder) == []


async def test_the_time_limit_stops_a_host_cleanly(tmp_path: Path):
    model = ScriptedModel("fake", "pick-place", "slow")
    run = await run_offline(
        "codex", model, tmp_path, RunRequest("fake", "pick-place", settings=settings(time_limit_s=3))
    )
    assert run.meta["stop_reason"] == "time_limit" and run.meta["finished"] and not run.meta["success"]
    assert run.meta["wall_s"] < 20 and leftover_processes(run.folder) == []


def faea_run(host: str, tmp_path: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    command = faea_command(
        "run", "--agent", host, "--model", "fake-model", "--benchmark", "fake", "--task", "pick-place"
    )
    return subprocess.run(
        [*command, "--out", str(tmp_path / "runs")],
        capture_output=True,
        text=True,
        timeout=300,
        env={**clean_environ(), **env},
        stdin=subprocess.DEVNULL,
    )


@pytest.mark.parametrize("host", ["claude", *HOSTS])
def test_faea_run_prints_the_hosts_own_reason_when_the_model_never_ran(host: str, tmp_path: Path):
    # The fake refuses every request as the real API refuses a model it does not have.
    model = ScriptedModel("fake", "pick-place", "unknown_model")
    with FAKES[host](model) as api, RecordingProxy() as proxy:
        done = faea_run(host, tmp_path, host_env(host, tmp_path / "home", api, proxy))
    assert done.returncode == 1 and json.loads(done.stdout)["stop_reason"] == "host_error", done.stderr
    said = {"claude": "Claude Code says: There's an issue with the selected model (fake-model)", "codex": NOT_FOUND}
    assert "faea: the task was not solved: " in done.stderr and said.get(host, NOT_FOUND) in done.stderr
    assert "the task was not solved (finished)" not in done.stderr
    meta = json.loads((tmp_path / "runs" / "fake" / "pick-place" / "seed-0" / "meta.json").read_text())
    assert meta["host_error"] and meta["tool_calls"] == 0 and meta["finished"]


@pytest.mark.parametrize("host", HOSTS)
def test_a_host_without_credentials_stops_before_anything_starts(host: str, tmp_path: Path):
    home = tmp_path / "home"
    (home / "codex").mkdir(parents=True)
    done = faea_run(host, tmp_path, {"HOME": str(home), "CODEX_HOME": str(home / "codex")})
    assert done.returncode == 2 and not (tmp_path / "runs" / "fake").exists()
    expected = "`codex login status`: Not logged in" if host == "codex" else "set GEMINI_API_KEY"
    assert (
        expected in done.stderr
        and ("faea codex login" if host == "codex" else "GOOGLE_GENAI_USE_VERTEXAI") in done.stderr
    )


def test_the_network_trace_sees_a_lookup_that_leaves_the_machine(tmp_path: Path):
    """The check's own control: a DNS lookup, traced as the CLIs are, is caught."""
    log = tmp_path / "net"
    trace = ["strace", "-f", "-qq", "--seccomp-bpf", "-e", f"trace={TRACED}", "-ff", "-o", str(log)]
    subprocess.run([*trace, "getent", "ahosts", "faea-offline-check.example"], capture_output=True, timeout=60)
    assert any(port == 53 for _, port in off_machine(log))
