"""`faea codex`, `faea gemini`, `--agent` and `mcp-config --host` as a user types them."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: pytest brings tomli
    import tomli as tomllib

from faea.launcher.hosts import base, get_host
from faea.launcher.hosts.base import HostUnavailableError
from tests.conftest import faea_command


def faea(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(faea_command(*args), capture_output=True, text=True, timeout=120, cwd=cwd)


def test_faea_codex_and_faea_gemini_run_the_pinned_clis():
    assert faea("codex", "--version").stdout.strip() == "codex-cli 0.169.0"
    assert faea("gemini", "--version").stdout.strip() == "0.61.0"


def test_a_cli_that_is_not_installed_says_what_to_run(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    monkeypatch.setattr(base, "PROJECT_HOSTS_DIR", tmp_path / "node_modules")
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("FAEA_HOSTS_DIR", raising=False)
    with pytest.raises(HostUnavailableError, match=r"not installed in this project .*make install"):
        get_host("gemini").executable()


def test_agent_names_are_checked_before_anything_starts(tmp_path: Path):
    done = faea("run", "--benchmark", "fake", "--task", "pick-place", "--agent", "gpt", "--out", str(tmp_path))
    assert done.returncode == 2 and "unknown agent 'gpt'; valid: auto, claude, codex, gemini, scripted" in done.stderr
    done = faea("run", "--benchmark", "fake", "--task", "pick-place", "--agent", "claude/codex")
    assert done.returncode == 2 and "a grid of agents ('/' between them) is for faea batch" in done.stderr
    done = faea("batch", "--benchmark", "fake", "--agent", "codex/codex", "--out", str(tmp_path))
    assert done.returncode == 2 and "an agent is named twice" in done.stderr
    assert not list(tmp_path.iterdir()), "nothing was made"


def test_mcp_config_writes_each_hosts_own_config_and_merges_it_into_a_file(tmp_path: Path):
    task = ("--benchmark", "fake", "--task", "pick-place")
    printed = faea("mcp-config", "--host", "codex", *task)
    assert printed.returncode == 0 and "faea codex mcp list" in printed.stderr
    assert tomllib.loads(printed.stdout)["mcp_servers"]["sim"]["args"][-4:] == ["--seed", "0", "--agent", "codex"]
    config = tmp_path / "config.toml"
    config.write_text('model = "gpt-x"\n')
    assert faea("mcp-config", "--host", "codex", *task, "-o", str(config)).returncode == 0
    assert tomllib.loads(config.read_text())["model"] == "gpt-x"
    settings = tmp_path / ".gemini" / "settings.json"
    done = faea("mcp-config", "--host", "gemini", *task, "-o", str(settings))
    assert done.returncode == 0 and '"trust": true' in settings.read_text()
    settings.write_text("{not json")
    done = faea("mcp-config", "--host", "gemini", *task, "-o", str(settings))
    assert done.returncode == 2 and f"cannot add the server to {settings}" in done.stderr
    assert settings.read_text() == "{not json", "a file it cannot read is left as it was"
