"""What every agent host is to the launcher: a small `Host` protocol, and where its CLI is installed.

A host is a coding-agent CLI that attaches `faea serve` over stdio and lets a model call its tools:
Claude Code (through the Claude Agent SDK), OpenAI's Codex CLI, Google's Gemini CLI. Each one builds
its own attach config, command line and environment, runs one session into a task folder, and
leaves there the transcript in its own format (``transcript.jsonl``) beside a normalized one
(``transcript.normalized.jsonl``, `faea.launcher.hosts.transcript`) that the audit and the reports
read the same way for every host.

The npm CLIs are pinned in ``tools/hosts/package.json`` and installed into the project by ``make
install`` (``tools/hosts/node_modules``), never globally; `installed_cli` finds them there (or in
``$FAEA_HOSTS_DIR``, another such ``node_modules`` folder).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from faea.agent_config import AgentSettings
from faea.contract.errors import UnavailableError

# The project's own installs of the npm host CLIs (`make install`: npm ci in tools/hosts).
PROJECT_HOSTS_DIR = Path(__file__).resolve().parents[2] / "tools" / "hosts" / "node_modules"
HOSTS_DIR_VARIABLE = "FAEA_HOSTS_DIR"
NOT_REPORTED = "not reported"


class HostUnavailableError(UnavailableError):
    """A host that cannot run here: its CLI is not installed, or it has no credentials; the message
    gives the host's own reason where it has one, and what to do."""


@dataclass(frozen=True)
class AttachConfig:
    """What `faea mcp-config --host H` writes: the host's own config text, where it usually lives,
    and the host's own command that shows the server attached."""

    text: str
    usual_path: str
    check: str


class Host(Protocol):
    """One agent host. `run` is one session on one task into `folder`: our server (`server_argv`)
    attached over stdio with the allowed tools only, `prompt` sent, the limits of `settings` kept;
    it returns the outcome for meta.json (the keys of `faea.launcher.claude.run_claude`'s)."""

    name: str
    label: str  # the product's own name, for messages
    reports_cost: bool  # False: cost_usd is None ("not reported") and --max-budget cannot be enforced

    def executable(self) -> Path:
        """The host's CLI; `HostUnavailableError` (with what to install) when it is not there."""

    def version(self) -> str | None: ...

    def check_ready(self, env: Mapping[str, str]) -> None:
        """Raise `HostUnavailableError` (with the host's own reason) when a run could not reach the model."""

    def attach_config(self, server_argv: list[str]) -> AttachConfig: ...

    async def run(
        self, settings: AgentSettings, folder: Path, prompt: str, server_argv: list[str]
    ) -> dict[str, Any]: ...


def installed_cli(package_bin: str, install_hint: str) -> Path:
    """The project's install of an npm host CLI (`package_bin`: its name under node_modules/.bin)."""
    roots = [Path(os.environ[HOSTS_DIR_VARIABLE])] if os.environ.get(HOSTS_DIR_VARIABLE) else []
    for root in [*roots, PROJECT_HOSTS_DIR]:
        candidate = root / ".bin" / package_bin
        if candidate.exists():
            return candidate
    on_path = shutil.which(package_bin)
    if on_path:
        return Path(on_path)
    raise HostUnavailableError(
        f"the {package_bin} CLI is not installed in this project ({PROJECT_HOSTS_DIR / '.bin'}); {install_hint}"
    )


def cli_version(executable: Path) -> str | None:
    """The first version-looking word of ``CLI --version`` (None when it does not answer)."""
    try:
        done = subprocess.run(
            [str(executable), "--version"], capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    words = [w for w in done.stdout.split() if w[:1].isdigit()]
    return words[-1] if done.returncode == 0 and words else None


def host_environment(settings: AgentSettings, **ours: str) -> dict[str, str]:
    """The CLI's environment: this process's, then the run's own (`settings.env`), then the host's
    isolation (`ours`), which wins."""
    return {**os.environ, **settings.env, **ours}
