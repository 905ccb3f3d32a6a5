"""Google's Gemini CLI as a host: ``gemini -p PROMPT --output-format stream-json``, our server as
``mcpServers.sim``.

The CLI runs with a home of its own inside the task folder (``GEMINI_CLI_HOME=gemini_home``), whose
``.gemini/settings.json`` faea writes: our server (trusted, its tools only), no other MCP server, no
built-in tools unless ``--coding-tools`` (``tools.core``), no usage statistics, telemetry or update
checks, and the API key as the way in (``GEMINI_API_KEY``; ``GOOGLE_GEMINI_BASE_URL`` moves the API,
as for a local fake). The run folder is trusted for the session (``GEMINI_CLI_TRUST_WORKSPACE``).
Gemini's own records of the session stay in ``gemini_home/.gemini/`` (its chats); its stream-json
events are ``transcript.jsonl``. It reports tokens, not cost (``cost_usd`` None; ``--max-budget``
not enforced; the turn and time limits are, by the launcher).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from faea.agent_config import SERVER_NAME, SIM_TOOLS, SKILL_TOOLS, AgentSettings
from faea.agent_config.host_configs import gemini_server, gemini_settings
from faea.launcher.hosts.base import AttachConfig, HostUnavailableError, cli_version, host_environment, installed_cli
from faea.launcher.hosts.cli_session import run_cli
from faea.launcher.hosts.transcript import SessionRecord
from faea.server.files import write_json

INSTALL_HINT = "run `make install` (npm ci in tools/hosts: @google/gemini-cli, pinned)"
PREFIX = f"mcp_{SERVER_NAME}_"  # Gemini names an MCP tool mcp_<server>_<tool>
CODING_TOOLS = ("run_shell_command", "read_file", "write_file", "replace", "glob", "grep_search", "list_directory")
TOOL_TIMEOUT_MS = 600_000
EXIT_CODES = {41: "authentication failed", 42: "bad input", 53: "turn limit", 55: "untrusted folder"}


def auth_type(env: Mapping[str, str]) -> str | None:
    """How the CLI reaches Gemini with what `env` holds: an API key, or Vertex AI; None: neither."""
    if env.get("GOOGLE_GENAI_USE_VERTEXAI", "").lower() in ("1", "true") and (
        env.get("GOOGLE_API_KEY") or env.get("GOOGLE_CLOUD_PROJECT")
    ):
        return "vertex-ai"
    return "gemini-api-key" if env.get("GEMINI_API_KEY") else None


class GeminiHost:
    name = "gemini"
    label = "Gemini CLI"
    reports_cost = False

    def executable(self) -> Path:
        return installed_cli("gemini", INSTALL_HINT)

    def version(self) -> str | None:
        return cli_version(self.executable())

    def check_ready(self, env: Mapping[str, str]) -> None:
        self.executable()
        if auth_type(env) is None:
            raise HostUnavailableError(
                "the Gemini CLI has no way to reach a model here: set GEMINI_API_KEY (with GOOGLE_GEMINI_BASE_URL "
                "for another endpoint), or GOOGLE_GENAI_USE_VERTEXAI=true with GOOGLE_API_KEY or GOOGLE_CLOUD_PROJECT "
                "(faea runs the CLI in a home of its own, so a `gemini` login is not used)"
            )

    def attach_config(self, server_argv: list[str]) -> AttachConfig:
        import json

        text = json.dumps(gemini_settings(server_argv), indent=2) + "\n"
        return AttachConfig(text, ".gemini/settings.json", "faea gemini mcp list")

    def settings(self, settings: AgentSettings, server_argv: list[str], env: Mapping[str, str]) -> dict[str, Any]:
        """The run's settings.json: our server and its tools, nothing else."""
        tools = list(SIM_TOOLS + (SKILL_TOOLS if settings.tools == "skills" else ()))
        core = [PREFIX + t for t in tools] + (list(CODING_TOOLS) if settings.coding_tools else [])
        return {
            "security": {"auth": {"selectedType": auth_type(env) or "gemini-api-key"}},
            "privacy": {"usageStatisticsEnabled": False},
            "telemetry": {"enabled": False},
            "general": {"enableAutoUpdate": False, "enableAutoUpdateNotification": False},
            # Gemini ends a session whose model repeats a tool call: a controller stepping toward one
            # target does; the turn and time limits bound a run instead.
            "model": {"disableLoopDetection": True},
            "tools": {"core": core},
            "mcp": {"allowed": [SERVER_NAME]},
            "mcpServers": {SERVER_NAME: gemini_server(server_argv, includeTools=tools, timeout=TOOL_TIMEOUT_MS)},
        }

    def command(self, settings: AgentSettings, prompt: str) -> list[str]:
        argv = [str(self.executable()), "--output-format", "stream-json", "--allowed-mcp-server-names", SERVER_NAME]
        argv += ["--extensions", "none"]
        if settings.coding_tools:
            argv += ["--approval-mode", "yolo"]  # nobody is there to confirm a shell command
        if settings.model:
            argv += ["--model", settings.model]
        return [*argv, "--prompt", prompt]

    async def run(self, settings: AgentSettings, folder: Path, prompt: str, server_argv: list[str]) -> dict[str, Any]:
        home = folder / "gemini_home"
        env = host_environment(settings, GEMINI_CLI_HOME=str(home), GEMINI_CLI_TRUST_WORKSPACE="true")
        write_json(home / ".gemini" / "settings.json", self.settings(settings, server_argv, env))
        record = SessionRecord(folder)
        events = GeminiEvents(record, settings.max_turns)
        try:
            ended = await run_cli(
                self.command(settings, prompt), env, folder, server_argv, settings.time_limit_s, events.take
            )
            events.flush_text()
        finally:
            record.close()
        stop_reason, host_error = events.stop_reason(ended.stopped, ended.returncode, ended.stderr_tail)
        models = sorted((events.stats.get("models") or {}).keys())
        stats = events.stats
        return record.outcome(
            {
                "input_tokens": stats.get("input_tokens"),
                "output_tokens": stats.get("output_tokens"),
                "cache_read_input_tokens": stats.get("cached"),
            },
            agent="gemini",
            host_version=self.version(),
            model=events.model or (models[0] if models else settings.model),
            model_requested=settings.model,
            models_used=models,
            stop_reason=stop_reason,
            host_error=host_error,
            agent_result=events.last_text,
            host_notices=events.notices[:20],
        )


class GeminiEvents:
    """``--output-format stream-json`` events into the session record, the stats and the host's errors."""

    def __init__(self, record: SessionRecord, max_turns: int | None) -> None:
        self.record, self.max_turns = record, max_turns
        self.model: str | None = None
        self.stats: dict[str, Any] = {}
        self.failure: str | None = None
        self.finished = False
        self.last_text: str | None = None
        self.notices: list[str] = []
        self._text: list[str] = []

    def take(self, event: dict[str, Any]) -> str | None:
        kind = event.get("type")
        if kind == "init":
            self.model = event.get("model")
        elif kind == "message" and event.get("role") == "assistant":
            self._text.append(str(event.get("content") or ""))
        elif kind == "tool_use":
            self.flush_text()
            if self.record.past_turn_limit(self.max_turns):
                return "turn_limit"
            name = str(event.get("tool_name"))
            server, tool = (SERVER_NAME, name.removeprefix(PREFIX)) if name.startswith(PREFIX) else (None, name)
            self.record.tool_call(str(event.get("tool_id")), server, tool, event.get("parameters"))
        elif kind == "tool_result":
            self.flush_text()
            error = event.get("error") if isinstance(event.get("error"), dict) else None
            text = str(event.get("output") if event.get("output") is not None else (error or {}).get("message", ""))
            self.record.tool_result(str(event.get("tool_id")), text, event.get("status") != "success")
        elif kind == "result":
            self.flush_text()
            self._result(event)
        elif kind == "error":  # the CLI's warnings (a loop it stopped, a retry): kept for meta.json
            self.notices.append(str(event.get("message") or event))
        return None

    def _result(self, event: dict[str, Any]) -> None:
        self.finished = True
        self.stats = event.get("stats") if isinstance(event.get("stats"), dict) else {}
        if event.get("status") != "success":
            error = event.get("error") if isinstance(event.get("error"), dict) else {}
            self.failure = str(error.get("message") or f"the session ended with status {event.get('status')}")
            self.record.error(self.failure)
        elif self.last_text is not None:
            self.record.result(self.last_text)

    def flush_text(self) -> None:
        """The reply's text so far (the CLI streams it in pieces) as one text record."""
        if self._text:
            self.last_text = "".join(self._text)
            self.record.text(self.last_text)
            self._text = []

    def stop_reason(self, stopped: str | None, returncode: int | None, stderr: str) -> tuple[str, str | None]:
        """Why the session ended, and the host's own words when it could not run (or went wrong)."""
        if stopped:
            return stopped, None
        if self.failure is not None:
            return "host_error", self.failure
        if not self.finished:
            lines = [line.strip() for line in stderr.splitlines() if line.strip()]
            why = EXIT_CODES.get(returncode or 0, f"exit status {returncode}")
            said = lines[-1][:2000] if lines else "the Gemini CLI ended without a result (see cli_stderr.log)"
            return "host_error", f"{said} ({why})"
        return "finished", None
