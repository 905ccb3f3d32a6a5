"""The README's attach commands, as written, with `faea claude` (the Claude Code CLI the SDK bundles) in place
of `claude`, in a fresh Claude Code configuration: the real CLI's health check connects to a real server,
and a check that never starts a try leaves no session folder behind."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from faea.cli.claude_command import bundled_claude
from tests.conftest import faea_command, skip_unless_installed
from tests.server.http_server import serve_http

if bundled_claude() is None:
    skip_unless_installed("the Claude Code CLI bundled with claude-agent-sdk (faea[agent]) is not installed")


def _fresh(home: Path) -> dict[str, str]:
    """A new user's Claude Code: its own home and config, nothing sent anywhere but to our servers."""
    home.mkdir(parents=True, exist_ok=True)
    return {
        **os.environ,
        "HOME": str(home),
        "CLAUDE_CONFIG_DIR": str(home / ".claude"),
        "XDG_CACHE_HOME": str(home / ".cache"),
        "CLAUDE_CODE_DISABLE_NONESSENTIAL_TRAFFIC": "1",
    }


def _faea(env: dict[str, str], cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        faea_command(*args), env=env, cwd=cwd, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL
    )


def test_the_readme_http_attach_commands_connect(tmp_path: Path):
    env = _fresh(tmp_path / "home")
    out = tmp_path / "runs"
    with serve_http(out, task="reach") as served:
        added = _faea(env, tmp_path, "claude", "mcp", "add", "--transport", "http", "sim", served.url)
        assert added.returncode == 0, added.stderr
        listed = _faea(env, tmp_path, "claude", "mcp", "list")
    assert listed.returncode == 0, listed.stderr
    assert re.search(rf"sim: {re.escape(served.url)} \(HTTP\) - ✔ Connected", listed.stdout), listed.stdout
    assert not [p for p in out.iterdir() if p.is_dir()], "a health check starts no try and leaves no session folder"


def test_a_stdio_health_check_leaves_no_session_folder(tmp_path: Path):
    env = _fresh(tmp_path / "home")
    out = tmp_path / "runs"
    serve = ["-m", "faea.cli", "serve", "--benchmark", "fake", "--task", "reach", "--out", str(out)]
    added = _faea(env, tmp_path, "claude", "mcp", "add", "sim", "--", sys.executable, *serve)
    assert added.returncode == 0, added.stderr
    listed = _faea(env, tmp_path, "claude", "mcp", "list")
    assert listed.returncode == 0 and "sim: " in listed.stdout and "✔ Connected" in listed.stdout, listed.stdout
    assert not out.exists() or not any(out.iterdir()), "a health check leaves no empty session folder in runs/"
    written = _faea(env, tmp_path, "mcp-config", "--benchmark", "fake", "--task", "reach", "-o", ".mcp.json")
    assert written.returncode == 0 and sys.executable in (tmp_path / ".mcp.json").read_text()
