"""The server's prompts through the real Claude Code CLI, offline: the slash command `/mcp__sim__coaching`
reaches the model as the coaching prompt filled with the served task's instruction. The only mock is the
model (a local fake Messages API), which cannot run here."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from faea.cli.claude_command import bundled_claude
from faea.launcher.offline.messages import FakeMessagesAPI, RecordingProxy, offline_env
from tests.conftest import skip_unless_installed

if bundled_claude() is None:
    skip_unless_installed("the Claude Code CLI bundled with claude-agent-sdk (faea[agent]) is not installed")


class Listener:
    """A model that only listens: it keeps every request and answers with one sentence."""

    def __init__(self) -> None:
        self.requests: list[dict[str, Any]] = []
        self._lock = threading.Lock()

    def reply(self, body: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        with self._lock:
            self.requests.append(body)
        return [{"type": "text", "text": "Understood."}], "end_turn"


def _texts(message: dict[str, Any]) -> str:
    content = message["content"]
    return content if isinstance(content, str) else " ".join(b.get("text", "") for b in content if isinstance(b, dict))


def test_the_coaching_slash_command_reaches_the_model_with_the_task(tmp_path: Path):
    serve = ["-m", "faea.cli", "serve", "--benchmark", "fake", "--task", "pick-place", "--out", str(tmp_path / "runs")]
    config = tmp_path / "mcp.json"
    config.write_text(json.dumps({"mcpServers": {"sim": {"type": "stdio", "command": sys.executable, "args": serve}}}))
    model = Listener()
    with FakeMessagesAPI(model) as api, RecordingProxy() as proxy:  # type: ignore[arg-type]
        env = offline_env(tmp_path / "home", api, proxy)
        done = subprocess.run(
            [
                str(bundled_claude()), "-p", "/mcp__sim__coaching", "--mcp-config", str(config), "--strict-mcp-config",
                "--allowedTools", "mcp__sim__*", "--tools", "", "--setting-sources", "", "--output-format", "stream-json",
                "--verbose",
            ],
            env={"PATH": "/usr/bin:/bin", **env},
            cwd=tmp_path,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=180,
        )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:] + done.stdout[-2000:]
    assert model.requests, "the CLI asked the model nothing"
    first = " ".join(_texts(m) for m in model.requests[0]["messages"] if m["role"] == "user")
    assert "Coaching Tips" in first and "pick up the cube and place it at the goal" in first, first[:2000]
    assert proxy.attempts == [], "nothing left the machine"
