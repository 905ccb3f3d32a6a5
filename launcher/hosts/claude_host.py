"""Claude Code as a host: the Claude Agent SDK path of `faea.launcher.claude`, as it was, plus the
normalized transcript (read back from the SDK's messages) and the CLI's version."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from faea.agent_config import AgentSettings
from faea.launcher.hosts.base import AttachConfig, HostUnavailableError, cli_version
from faea.launcher.hosts.transcript import SessionRecord
from faea.server.files import read_json_lines

INSTALL_HINT = "install faea[agent] (claude-agent-sdk bundles the Claude Code CLI)"


class ClaudeHost:
    name = "claude"
    label = "Claude Code"
    reports_cost = True

    def executable(self) -> Path:
        try:
            import claude_agent_sdk
        except ImportError:
            raise HostUnavailableError(f"the Claude Agent SDK is not installed; {INSTALL_HINT}") from None
        path = Path(claude_agent_sdk.__file__).parent / "_bundled" / "claude"
        if not path.is_file():
            raise HostUnavailableError(f"the Claude Agent SDK here bundles no Claude Code CLI; {INSTALL_HINT}")
        return path

    def version(self) -> str | None:
        return cli_version(self.executable())

    def check_ready(self, env: Mapping[str, str]) -> None:
        # A login is the CLI's to check (an API key, or `claude /login`): its own reason comes back as the
        # run's host_error when the model never ran.
        self.executable()

    def attach_config(self, server_argv: list[str]) -> AttachConfig:
        command, *args = server_argv
        config = {"mcpServers": {"sim": {"type": "stdio", "command": command, "args": args}}}
        return AttachConfig(json.dumps(config, indent=2) + "\n", ".mcp.json", "faea claude mcp list")

    async def run(self, settings: AgentSettings, folder: Path, prompt: str, server_argv: list[str]) -> dict[str, Any]:
        from faea.launcher.claude import run_claude

        try:
            outcome = await run_claude(settings, folder, prompt, server_argv)
        finally:
            normalize_claude(folder)
        return {**outcome, "host_version": self.version()}


def normalize_claude(folder: Path) -> None:
    """``transcript.normalized.jsonl`` from the SDK's messages (``transcript.jsonl``)."""
    path = folder / "transcript.jsonl"
    records, _ = read_json_lines(path) if path.exists() else ([], [])
    record = SessionRecord(folder, tool_log=False)  # the SDK hooks wrote the tool-call log
    try:
        for entry in records:
            _message(record, str(entry.get("type")), entry.get("message") or {})
    finally:
        record.close()


def _message(record: SessionRecord, kind: str, message: dict[str, Any]) -> None:
    if kind == "ResultMessage":
        if isinstance(message.get("result"), str):
            (record.error if message.get("is_error") else record.result)(message["result"])
        return
    content = message.get("content")
    for block in content if isinstance(content, list) else []:
        if not isinstance(block, dict):
            continue
        if kind == "AssistantMessage" and "name" in block and "input" in block:
            server, tool = _split(str(block["name"]))
            record.tool_call(str(block.get("id")), server, tool, block["input"])
        elif kind == "AssistantMessage" and isinstance(block.get("text"), str):
            record.text(block["text"])
        elif kind == "UserMessage" and "tool_use_id" in block:
            record.tool_result(
                str(block["tool_use_id"]), _block_text(block.get("content")), bool(block.get("is_error"))
            )


def _split(name: str) -> tuple[str | None, str]:
    """``mcp__sim__reset`` -> ("sim", "reset"); a built-in tool's name -> (None, name)."""
    if name.startswith("mcp__") and name.count("__") >= 2:
        _, server, tool = name.split("__", 2)
        return server, tool
    return None, name


def _block_text(content: Any) -> str:
    if isinstance(content, str):
        return content
    if isinstance(content, list):
        return "".join(str(b.get("text", "")) for b in content if isinstance(b, dict))
    return ""
