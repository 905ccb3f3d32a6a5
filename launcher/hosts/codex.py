"""OpenAI's Codex CLI as a host: ``codex exec --json``, our server as ``mcp_servers.sim``.

Everything is given on the command line (``-c`` overrides) and the user's config.toml is not read
(``--ignore-user-config``: no other MCP servers, profiles or rules leak in; the login in
``$CODEX_HOME`` still works). Without ``--coding-tools`` Codex's own tools are switched off (shell,
exec sessions, patches, images, web search, sub-agents, goals, apps, plugins); what stays is Codex's
MCP resource readers, which read only our server.

The model: Codex's own provider (its login, or ``CODEX_API_KEY``), unless ``OPENAI_API_KEY`` is set,
when a provider of ours sends the Responses API to ``OPENAI_BASE_URL`` (default OpenAI's) with that
key; Codex itself ignores ``OPENAI_BASE_URL``. Codex reports tokens, not cost: ``cost_usd`` is None
and ``--max-budget`` is not enforced (the turn and time limits are, by the launcher).

Codex's own records: the ``--json`` events (``transcript.jsonl``) and its rollout
(``codex_rollout.jsonl``, copied from ``$CODEX_HOME/sessions``), which names the model each reply
came from.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from faea.agent_config import SERVER_NAME, SIM_TOOLS, SKILL_TOOLS, AgentSettings
from faea.agent_config.host_configs import codex_config, codex_server, toml_value
from faea.launcher.hosts.base import AttachConfig, HostUnavailableError, cli_version, host_environment, installed_cli
from faea.launcher.hosts.cli_session import run_cli
from faea.launcher.hosts.transcript import SessionRecord
from faea.server.files import read_json_lines

INSTALL_HINT = "run `make install` (npm ci in tools/hosts: @openai/codex, pinned)"
PROVIDER = "faea-openai"
DEFAULT_BASE_URL = "https://api.openai.com/v1"
# Codex's own tools, off unless --coding-tools; network side-channels (plugin sync, analytics,
# endless reconnects) off always.
CODING_FEATURES = ("shell_tool", "unified_exec")
OTHER_FEATURES = ("view_image", "image_generation", "goals", "multi_agent", "apps", "plugins", "memories")
ALWAYS_OFF = ("unbounded_connection_retries",)
# Variables the server needs from the launcher's environment (Codex passes an MCP server only a few).
SERVER_ENV_PREFIXES = ("FAEA_", "MUJOCO_", "PYOPENGL_", "EGL_", "VK_", "MESA_", "LIBGL_", "PYTHON", "LD_", "XDG_")


class CodexHost:
    name = "codex"
    label = "Codex CLI"
    reports_cost = False

    def executable(self) -> Path:
        return installed_cli("codex", INSTALL_HINT)

    def version(self) -> str | None:
        return cli_version(self.executable())

    def check_ready(self, env: Mapping[str, str]) -> None:
        codex = self.executable()
        if env.get("OPENAI_API_KEY") or env.get("CODEX_API_KEY"):
            return
        done = subprocess.run(
            [str(codex), "login", "status"],
            capture_output=True,
            text=True,
            timeout=60,
            env=dict(env),
            stdin=subprocess.DEVNULL,
        )
        if done.returncode != 0:
            said = (done.stdout.strip() or done.stderr.strip().splitlines()[-1:] or ["no answer"])[-1]
            raise HostUnavailableError(
                f"the Codex CLI cannot reach a model (`codex login status`: {said}); run `faea codex login`, "
                "or set OPENAI_API_KEY (with OPENAI_BASE_URL for another Responses API endpoint)"
            )

    def attach_config(self, server_argv: list[str]) -> AttachConfig:
        return AttachConfig(codex_config(server_argv), "~/.codex/config.toml", "faea codex mcp list")

    def command(self, settings: AgentSettings, folder: Path, prompt: str, server_argv: list[str]) -> list[str]:
        env = host_environment(settings)
        tools = list(SIM_TOOLS + (SKILL_TOOLS if settings.tools == "skills" else ()))
        server = codex_server(
            server_argv,
            env_vars=sorted(k for k in env if k.startswith(SERVER_ENV_PREFIXES)),
            enabled_tools=tools,
        )
        overrides: dict[str, Any] = {
            f"mcp_servers.{SERVER_NAME}": server,
            "web_search": "disabled",
            "approval_policy": "never",
            "analytics.enabled": False,
            "feedback.enabled": False,
            "check_for_update_on_startup": False,
            "history.persistence": "none",
        }
        if env.get("OPENAI_API_KEY"):
            overrides["model_provider"] = PROVIDER
            overrides[f"model_providers.{PROVIDER}"] = {
                "name": "OpenAI Responses API (faea)",
                "base_url": env.get("OPENAI_BASE_URL") or DEFAULT_BASE_URL,
                "env_key": "OPENAI_API_KEY",
                "wire_api": "responses",
                "request_max_retries": 1,
                "stream_max_retries": 1,
            }
        off = ALWAYS_OFF + OTHER_FEATURES + (() if settings.coding_tools else CODING_FEATURES)
        argv = [str(self.executable()), "exec", "--json", "--skip-git-repo-check", "--ignore-user-config"]
        argv += ["--ignore-rules", "--cd", str(folder)]
        argv += ["--sandbox", "workspace-write" if settings.coding_tools else "read-only"]
        for key, value in overrides.items():
            argv += ["-c", f"{key}={toml_value(value)}"]
        for feature in off:
            argv += ["--disable", feature]
        if settings.model:
            argv += ["--model", settings.model]
        return [*argv, "--", prompt]

    async def run(self, settings: AgentSettings, folder: Path, prompt: str, server_argv: list[str]) -> dict[str, Any]:
        record = SessionRecord(folder)
        events = CodexEvents(record, settings.max_turns)
        try:
            ended = await run_cli(
                self.command(settings, folder, prompt, server_argv),
                host_environment(settings),
                folder,
                server_argv,
                settings.time_limit_s,
                events.take,
            )
        finally:
            record.close()
        rollout = copy_rollout(host_environment(settings), events.thread_id, folder)
        models = models_in_rollout(rollout)
        stop_reason, host_error = events.stop_reason(ended.stopped, ended.stderr_tail)
        usage = events.usage
        return record.outcome(
            {
                "input_tokens": usage.get("input_tokens"),
                "output_tokens": usage.get("output_tokens"),
                "cache_read_input_tokens": usage.get("cached_input_tokens"),
            },
            agent="codex",
            host_version=self.version(),
            model=models[0] if models else settings.model,
            model_requested=settings.model,
            models_used=models,
            stop_reason=stop_reason,
            host_error=host_error,
            agent_result=events.last_message,
            host_notices=events.notices[:20],
        )


class CodexEvents:
    """``codex exec --json`` events into the session record, the usage and the host's errors."""

    def __init__(self, record: SessionRecord, max_turns: int | None) -> None:
        self.record, self.max_turns = record, max_turns
        self.thread_id: str | None = None
        self.usage: dict[str, int] = {}
        self.last_message: str | None = None
        self.failure: str | None = None
        self.notices: list[str] = []
        self.completed = False

    def take(self, event: dict[str, Any]) -> str | None:
        kind = event.get("type")
        item = event.get("item") if isinstance(event.get("item"), dict) else {}
        if kind == "thread.started":
            self.thread_id = event.get("thread_id")
        elif kind == "item.started" and item.get("type") == "mcp_tool_call":
            if self.record.past_turn_limit(self.max_turns):
                return "turn_limit"
            self.record.tool_call(str(item.get("id")), item.get("server"), str(item.get("tool")), item.get("arguments"))
        elif kind == "item.completed":
            self._item(item)
        elif kind == "turn.completed":
            self.completed = True
            for key, value in (event.get("usage") or {}).items():
                if isinstance(value, int):
                    self.usage[key] = self.usage.get(key, 0) + value
            if self.last_message is not None:
                self.record.result(self.last_message)
        elif kind == "error":  # the CLI's warnings and retries, kept for meta.json
            self.notices.append(str(event.get("message")))
        elif kind == "turn.failed":
            self.failure = str((event.get("error") or {}).get("message") or "the turn failed")
            self.record.error(self.failure)
        return None

    def _item(self, item: dict[str, Any]) -> None:
        kind = item.get("type")
        if kind == "mcp_tool_call":
            error = item.get("error")
            result = item.get("result") or {}
            text = (error or {}).get("message") if error else _content_text(result.get("content"))
            failed = bool(error) or item.get("status") == "failed" or bool(result.get("is_error"))
            self.record.tool_result(str(item.get("id")), str(text or ""), failed)
        elif kind == "agent_message":
            self.last_message = str(item.get("text") or "")
            self.record.text(self.last_message)
        elif kind == "command_execution":  # the shell, with --coding-tools
            call_id = str(item.get("id"))
            self.record.tool_call(call_id, None, "exec_command", {"command": item.get("command")})
            self.record.tool_result(
                call_id, str(item.get("aggregated_output") or ""), item.get("exit_code") not in (0, None)
            )
        elif kind == "error":
            self.notices.append(str(item.get("message")))
        elif kind == "file_change":
            call_id = str(item.get("id"))
            self.record.tool_call(call_id, None, "apply_patch", {"changes": item.get("changes")})
            self.record.tool_result(call_id, str(item.get("status") or ""), item.get("status") == "failed")

    def stop_reason(self, stopped: str | None, stderr: str) -> tuple[str, str | None]:
        """Why the session ended, and the host's own words when it could not run (or went wrong)."""
        if stopped:
            return stopped, None
        if self.failure is not None:
            return "host_error", self.failure
        if not self.completed:
            said = _last_error(stderr)
            if "MCP server" in said:
                return f"server_failed_to_start ({said}; see server/ and cli_stderr.log)", said
            return "host_error", said
        return "finished", None


def _content_text(content: Any) -> str:
    if not isinstance(content, list):
        return ""
    return "".join(str(block.get("text", "")) for block in content if isinstance(block, dict))


def _last_error(stderr: str) -> str:
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if re.search(r"\b(error|Error|ERROR)\b", line)]
    return (errors or lines or ["the Codex CLI ended without a result (see cli_stderr.log)"])[-1][:2000]


def copy_rollout(env: Mapping[str, str], thread_id: str | None, folder: Path) -> Path | None:
    """Codex's rollout of the session (``$CODEX_HOME/sessions/.../rollout-...-THREAD.jsonl``), copied into the folder."""
    if not thread_id:
        return None
    home = Path(env.get("CODEX_HOME") or Path(env.get("HOME") or os.path.expanduser("~")) / ".codex")
    found = sorted((home / "sessions").glob(f"**/rollout-*{thread_id}.jsonl"))
    if not found:
        return None
    return Path(shutil.copyfile(found[-1], folder / "codex_rollout.jsonl"))


def models_in_rollout(rollout: Path | None) -> list[str]:
    """The models the session's turns ran on, as Codex recorded them."""
    if rollout is None:
        return []
    records, _ = read_json_lines(rollout)
    models = [
        r["payload"]["model"]
        for r in records
        if r.get("type") == "turn_context" and isinstance(r.get("payload"), dict) and r["payload"].get("model")
    ]
    return sorted(set(models))
