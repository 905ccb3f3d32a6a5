"""Agent hosts by name, imported only when asked for (as the benchmarks are, `faea.adapters.registry`).

Each entry names the module of one host (a `faea.launcher.hosts.base.Host`) and what to install
when it cannot be imported. ``scripted`` is no host of a model: `faea.launcher.run` runs faea's own
scripted agent for it, over the same tools.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from faea.contract.errors import UnknownNameError
from faea.launcher.hosts.base import Host, HostUnavailableError


class UnknownHostError(UnknownNameError):
    """An agent name that is not registered; the message lists the registered ones."""


@dataclass(frozen=True)
class HostEntry:
    module: str
    factory: str
    requirement: str  # what to install when the import fails

    def load(self) -> Host:
        try:
            module = importlib.import_module(self.module)
        except ImportError as exc:
            raise HostUnavailableError(f"{self.module} cannot be imported ({exc}); install {self.requirement}") from exc
        return getattr(module, self.factory)()


HOSTS: dict[str, HostEntry] = {
    "claude": HostEntry("faea.launcher.hosts.claude_host", "ClaudeHost", "faea[agent] (claude-agent-sdk)"),
    "codex": HostEntry("faea.launcher.hosts.codex", "CodexHost", "faea, then `make install` (tools/hosts)"),
    "gemini": HostEntry("faea.launcher.hosts.gemini", "GeminiHost", "faea, then `make install` (tools/hosts)"),
}
SCRIPTED = "scripted"


def host_names() -> list[str]:
    """The hosts of a model, in the order reports list them."""
    return list(HOSTS)


def agent_names() -> list[str]:
    """What `--agent` takes: every host, and the scripted agent."""
    return [*HOSTS, SCRIPTED]


def get_host(name: str) -> Host:
    """The host registered under `name`; an unknown name lists the valid ones."""
    try:
        entry = HOSTS[name]
    except KeyError:
        raise UnknownHostError(
            f"unknown agent host {str(name)[:200]!r}; valid: {', '.join(host_names())} (or {SCRIPTED})"
        ) from None
    return entry.load()
