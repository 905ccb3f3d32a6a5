"""Each host attached as a user attaches it: `faea mcp-config --host H` writes the host's own config,
the host's own `mcp list` (through `faea codex` / `faea gemini`) reports the server, and one headless
session through the real CLI, with the stdio connection tapped (`mcp_probe`), measures what the host
does with the server's MCP features: the row of docs/hosts.md's table, which must say what was measured."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from faea.agent_config.host_configs import merge_codex_config, merge_gemini_settings
from faea.launcher.hosts import get_host
from faea.launcher.offline.hosts import FAKES, clean_environ, host_env
from faea.launcher.offline.messages import RecordingProxy
from tests.conftest import faea_command
from tests.launcher.hosts.mcp_probe import EPISODE_STEPS, TOOL_TIMEOUT_S, ProbeModel, measure, tapped

DOCS = Path(__file__).parents[3] / "docs" / "hosts.md"
CODEX_ROOT = """model = "fake-model"
model_provider = "fake"

[model_providers.fake]
name = "fake"
base_url = "{url}/v1"
env_key = "OPENAI_API_KEY"
wire_api = "responses"

[features]
plugins = false
apps = false
unbounded_connection_retries = false
"""
GEMINI_USER = {
    "security": {"auth": {"selectedType": "gemini-api-key"}},
    "privacy": {"usageStatisticsEnabled": False},
    "general": {"enableAutoUpdate": False, "enableAutoUpdateNotification": False},
}


def faea(*args: str, env: dict[str, str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        faea_command(*args), capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd, stdin=subprocess.DEVNULL
    )


def documented(host: str) -> tuple[str, dict[str, str]]:
    """docs/hosts.md's row for `host` in its table of MCP features: the host as named there, and the cells."""
    section = DOCS.read_text().split("## MCP features, as measured")[1]
    lines = [line for line in section.split("\n\n| ")[1].splitlines() if line.strip()]
    lines = ["| " + lines[0], *[line for line in lines[1:] if line.startswith("|")]]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    for line in lines[2:]:
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        if cells[0].lower().startswith(host):
            return cells[0], dict(zip(header[1:], cells[1:], strict=True))
    raise AssertionError(f"docs/hosts.md has no row for {host}")


def server_argv(config: dict) -> list[str]:
    entry = config["mcpServers"]["sim"]
    return [entry["command"], *entry["args"]]


def attach_codex(project: Path, env: dict[str, str], api_url: str, log: Path) -> list[str]:
    config = Path(env["CODEX_HOME"]) / "config.toml"
    config.write_text(CODEX_ROOT.format(url=api_url))
    written = faea("mcp-config", "--host", "codex", *TASK, "-o", str(config), env=env, cwd=project)
    assert written.returncode == 0 and "faea codex mcp list" in written.stderr, written.stderr
    listed = faea("codex", "mcp", "list", env=env, cwd=project)
    assert listed.returncode == 0 and re.search(r"^sim\s.*faea\.cli serve .*enabled", listed.stdout, re.M), (
        listed.stdout
    )
    table = config.read_text().split("[mcp_servers.sim]")[1]  # faea writes its values as JSON-compatible TOML
    values = dict(line.split(" = ", 1) for line in table.strip().splitlines())
    argv = [json.loads(values["command"]), *json.loads(values["args"])]
    assert json.loads(values["required"]) is True, "Codex leaves a server slow to start out unless it is required"
    config.write_text(merge_codex_config(config.read_text(), tapped(argv, log, sys.executable)))
    config.write_text(
        config.read_text().replace("tool_timeout_sec = 600", f"tool_timeout_sec = {TOOL_TIMEOUT_S['codex']}")
    )
    return ["codex", "exec", "--json", "--skip-git-repo-check", "Solve the task with the sim tools."]


def attach_gemini(project: Path, env: dict[str, str], log: Path) -> list[str]:
    settings = project / ".gemini" / "settings.json"
    written = faea("mcp-config", "--host", "gemini", *TASK, "-o", str(settings), env=env, cwd=project)
    assert written.returncode == 0 and "faea gemini mcp list" in written.stderr, written.stderr
    listed = faea("gemini", "mcp", "list", env=env, cwd=project)
    shown = listed.stdout + listed.stderr  # Gemini prints its list on stderr
    assert listed.returncode == 0 and re.search(r"sim: .*faea\.cli serve.*Connected", shown), shown
    config = json.loads(settings.read_text())
    settings.write_text(merge_gemini_settings(settings.read_text(), tapped(server_argv(config), log, sys.executable)))
    config = json.loads(settings.read_text())
    config["mcpServers"]["sim"]["timeout"] = TOOL_TIMEOUT_S["gemini"] * 1000
    settings.write_text(json.dumps(config))
    return ["gemini", "--output-format", "stream-json", "-m", "fake-model", "-p", "Solve the task with the sim tools."]


def attach_claude(project: Path, env: dict[str, str], log: Path) -> list[str]:
    config_path = project / "sim.mcp.json"
    written = faea("mcp-config", "--host", "claude", *TASK, "-o", str(config_path), env=env, cwd=project)
    assert written.returncode == 0, written.stderr
    config = json.loads(config_path.read_text())
    command, *args = tapped(server_argv(config), log, sys.executable)
    config["mcpServers"]["sim"] |= {"command": command, "args": args}
    config_path.write_text(json.dumps(config))
    env["MCP_TOOL_TIMEOUT"] = str(TOOL_TIMEOUT_S["claude"] * 1000)
    readers = "ListMcpResourcesTool,ReadMcpResourceTool"
    return [
        "claude", "-p", "Solve the task with the sim tools.", "--mcp-config", str(config_path), "--strict-mcp-config",
        "--allowedTools", f"mcp__sim__*,{readers}", "--tools", readers, "--setting-sources", "", "--model", "fake-model",
        "--output-format", "stream-json", "--verbose",
    ]  # fmt: skip


TASK = ("--benchmark", "fake", "--task", "slow", "--max-episode-steps", EPISODE_STEPS)


@pytest.mark.parametrize("host", ["claude", "codex", "gemini"])
def test_the_host_attached_as_a_user_attaches_it_does_what_docs_hosts_says(host: str, tmp_path: Path):
    project, log = tmp_path / "project", tmp_path / "mcp.jsonl"
    project.mkdir()
    model = ProbeModel()
    with FAKES[host](model) as api, RecordingProxy() as proxy:
        env = {**clean_environ(), **host_env(host, tmp_path / "home", api, proxy)}
        if host == "gemini":
            env |= {"GEMINI_CLI_HOME": str(tmp_path / "home"), "GEMINI_CLI_TRUST_WORKSPACE": "true"}
            (tmp_path / "home" / ".gemini").mkdir(parents=True)
            (tmp_path / "home" / ".gemini" / "settings.json").write_text(json.dumps(GEMINI_USER))
        if host == "codex":
            command = attach_codex(project, env, api.url, log)
        elif host == "gemini":
            command = attach_gemini(project, env, log)
        else:
            command = attach_claude(project, env, log)
        done = faea(*command, env=env, cwd=project, timeout=300)
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-2000:])
    raw = model.requests if host == "claude" else api.bodies
    measured = measure(log, model, raw)
    print(host, json.dumps(measured))
    named, cells = documented(host)
    assert measured == cells, "docs/hosts.md must say what was measured"
    assert get_host(host).version() in named, "the table names the version measured"
    assert proxy.attempts == []
