"""The attach configs of the other hosts, in each one's own format (Claude's is `faea.agent_config.mcp_config`).

* Codex CLI: a ``[mcp_servers.sim]`` table of ``$CODEX_HOME/config.toml`` (default ``~/.codex``);
* Gemini CLI: ``mcpServers.sim`` of a ``settings.json`` (``~/.gemini/`` or the project's ``.gemini/``).

`merge_codex_config` and `merge_gemini_settings` put ours into an existing file without touching the
rest of it (`faea mcp-config --host H -o FILE`).
"""

from __future__ import annotations

import json
import re
from typing import Any

SERVER_NAME = "sim"
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key)


def toml_value(value: Any) -> str:
    """A TOML value (inline tables for mappings): JSON's string escapes are TOML's too."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML form for {type(value).__name__}")


# Codex leaves an optional server that takes more than a second to start out of the model's tools
# (faea serve takes longer: its imports), and cuts a tool call off at 60 s (a long skill call).
CODEX_SERVER_KEYS = {"required": True, "startup_timeout_sec": 120, "tool_timeout_sec": 600}


def codex_server(server_argv: list[str], **extra: Any) -> dict[str, Any]:
    """The ``mcp_servers.sim`` entry that starts `server_argv` over stdio (`extra`: more of its keys)."""
    command, *args = server_argv
    return {"command": command, "args": args, **CODEX_SERVER_KEYS, **extra}


def codex_config(server_argv: list[str]) -> str:
    """``[mcp_servers.sim]`` as config.toml text."""
    lines = [f"[mcp_servers.{SERVER_NAME}]"]
    lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in codex_server(server_argv).items()]
    return "\n".join(lines) + "\n"


def merge_codex_config(existing: str, server_argv: list[str]) -> str:
    """`existing` config.toml text with its ``[mcp_servers.sim]`` table (and sub-tables) replaced by ours,
    or ours appended; every other line kept as it was."""
    header = re.compile(rf"^\s*\[\s*mcp_servers\s*\.\s*(\"{SERVER_NAME}\"|{SERVER_NAME})\s*(\]|\.)")
    kept, skipping = [], False
    for line in existing.splitlines():
        if line.lstrip().startswith("["):
            skipping = bool(header.match(line))
        if not skipping:
            kept.append(line)
    text = "\n".join(kept).rstrip("\n")
    return (text + "\n\n" if text else "") + codex_config(server_argv)


def gemini_server(server_argv: list[str], **extra: Any) -> dict[str, Any]:
    """The ``mcpServers.sim`` entry of a Gemini settings.json. ``trust``: the simulator's tools run without
    a confirmation prompt each (a headless run has nobody to answer one)."""
    command, *args = server_argv
    return {"command": command, "args": args, "trust": True, **extra}


def gemini_settings(server_argv: list[str]) -> dict[str, Any]:
    return {"mcpServers": {SERVER_NAME: gemini_server(server_argv)}}


def merge_gemini_settings(existing: str, server_argv: list[str]) -> str:
    """`existing` settings.json text with our server in its ``mcpServers`` (every other setting kept)."""
    settings = json.loads(existing) if existing.strip() else {}
    if not isinstance(settings, dict):
        raise ValueError("a Gemini settings.json holds one JSON object")
    servers = settings.setdefault("mcpServers", {})
    if not isinstance(servers, dict):
        raise ValueError("its mcpServers is not a JSON object")
    servers[SERVER_NAME] = gemini_server(server_argv)
    return json.dumps(settings, indent=2) + "\n"
