"""Everything that attaches the faea server to an agent, in one place.

* `serve_args`: the `faea serve` command line for a task (the launcher, the scripted agent,
  `faea debug` and `faea mcp-config` all build it here);
* `mcp_config`: the JSON Claude Code takes with ``claude --mcp-config`` (and `faea mcp-config` writes);
* `AgentSettings` + `sdk_options`: the Claude Agent SDK options the launcher runs with.

By default the agent gets only the simulator's tools: no shell, no file reads or writes, so it
cannot read simulator internals or other tasks' results. ``coding_tools=True`` opts into the
coding tools (as in the paper, whose agent wrote scripts).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

SERVER_NAME = "sim"
SIM_TOOLS = ("reset", "get_obs", "step", "check_success", "record")
# `faea serve --tools skills` (the same as `faea.contract.skills.SKILLS`, which this package may not import)
SKILL_TOOLS = (
    "pick",
    "place",
    "push",
    "insert",
    "upright",
    "open",
    "close",
    "turn_on",
    "turn_off",
    "press",
    "reach",
    "wipe",
)
CODING_TOOLS = ("Bash", "Read", "Write", "Edit", "Glob", "Grep")
# None: the Claude Code CLI's own default model (a pinned name would go stale as models ship); the
# model the CLI reports it used is recorded in each run's meta.json. `--model` pins one.
DEFAULT_MODEL: str | None = None


def serve_args(
    benchmark: str,
    task: str,
    *,
    seed: int = 0,
    session_dir: Path | None = None,
    out: Path | None = None,
    max_tries: int | None = None,
    max_episode_steps: int | None = None,
    step_timeout: float | None = None,
    allow_task_switch: bool = False,
    agent: str = "claude",
    python: str = sys.executable,
    perturb: str | None = None,
    observation: str | None = None,
    safety: str | None = None,
    view_port: int | None = None,
    tools: str | None = None,
) -> list[str]:
    """The command (argv) that starts `faea serve` over stdio for one task.

    `perturb`, `observation` and `safety` are the serve options of the same names, as text
    (``Perturbation.label()``, ``SafetyLimits.label()``); None leaves each at its default.
    """
    args = [python, "-m", "faea.cli", "serve", "--benchmark", benchmark, "--task", task, "--seed", str(seed)]
    args += ["--agent", agent]
    options: dict[str, object | None] = {
        "--session-dir": session_dir,
        "--out": out,
        "--max-tries": max_tries,
        "--max-episode-steps": max_episode_steps,
        "--step-timeout": step_timeout,
        "--perturb": perturb,
        "--observation": observation,
        "--safety": safety,
        "--view-port": view_port,
        "--tools": tools,
    }
    for flag, value in options.items():
        if value is not None:
            args += [flag, str(value)]
    if allow_task_switch:
        args.append("--allow-task-switch")
    return args


def mcp_config(benchmark: str, task: str, **kwargs: Any) -> dict[str, Any]:
    """An MCP config for ``claude --mcp-config FILE`` that serves one task over stdio."""
    command, *args = serve_args(benchmark, task, **kwargs)
    return {"mcpServers": {SERVER_NAME: {"type": "stdio", "command": command, "args": args}}}


def allowed_tool_names(coding_tools: bool = False, tools: str = "primitives") -> list[str]:
    """The tools an agent may call: the server's (with `tools` "skills", the skill tier's too), and
    the coding tools when asked for."""
    names = [f"mcp__{SERVER_NAME}__{tool}" for tool in SIM_TOOLS + (SKILL_TOOLS if tools == "skills" else ())]
    return names + list(CODING_TOOLS) if coding_tools else names


@dataclass(frozen=True)
class AgentSettings:
    """The knobs of one agent run; limits of None mean no limit."""

    model: str | None = DEFAULT_MODEL  # None: the CLI's own default
    max_turns: int | None = 200
    max_tries: int | None = None
    time_limit_s: float | None = 1800.0
    max_budget_usd: float | None = 10.0
    coding_tools: bool = False
    max_episode_steps: int | None = None
    env: dict[str, str] = field(default_factory=dict)
    # What the server does to observations and motions (`faea serve --perturb/--observation/--safety`).
    perturb: str | None = None
    observation: str = "state"
    safety: str | None = None
    view_port: int | None = None  # the session's live view (`faea serve --view-port`); None: none
    tools: str = "primitives"  # the server's tool tier (`faea serve --tools`)

    def serve_options(self) -> dict[str, Any]:
        """The serve_args keywords these settings imply."""
        return {
            "perturb": self.perturb,
            "observation": self.observation if self.observation != "state" else None,
            "safety": self.safety,
            "view_port": self.view_port,
            "tools": self.tools if self.tools != "primitives" else None,
        }


def sdk_options(
    settings: AgentSettings,
    server_argv: list[str],
    *,
    cwd: Path,
    hooks: dict[str, Any] | None = None,
    stderr: Any = None,
) -> Any:
    """`ClaudeAgentOptions` for one task: our server attached over stdio, nothing else."""
    from claude_agent_sdk import ClaudeAgentOptions

    command, *args = server_argv
    return ClaudeAgentOptions(
        mcp_servers={SERVER_NAME: {"type": "stdio", "command": command, "args": args}},
        strict_mcp_config=True,  # ignore any MCP servers configured on the machine
        allowed_tools=allowed_tool_names(settings.coding_tools, settings.tools),
        tools=list(CODING_TOOLS) if settings.coding_tools else [],  # built-in tools offered at all
        permission_mode="default",  # `bypassPermissions` is refused as root; allowed_tools suffices
        setting_sources=[],  # no user/project settings leak into a benchmark run
        model=settings.model,
        max_turns=settings.max_turns,
        max_budget_usd=settings.max_budget_usd,
        cwd=str(cwd),
        env=dict(settings.env),
        hooks=hooks,
        stderr=stderr,
    )
