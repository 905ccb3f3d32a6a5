"""`faea claude ARGS...`: the Claude Code CLI that the Claude Agent SDK bundles (what `faea run` drives),
for a machine without the npm package (`npm install -g @anthropic-ai/claude-code` gives `claude` itself).

It runs the bundled binary with the arguments as given, so the README's attach commands work as written
with `faea claude` in place of `claude`: ``faea claude mcp add --transport http sim URL``,
``faea claude mcp list``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from faea.cli.arguments import fail


def bundled_claude() -> Path | None:
    """The Claude Code CLI inside the installed claude-agent-sdk wheel, if there is one."""
    try:
        import claude_agent_sdk
    except ImportError:
        return None
    path = Path(claude_agent_sdk.__file__).parent / "_bundled" / "claude"
    return path if path.is_file() else None


def cmd_claude(args: argparse.Namespace) -> int:
    cli = bundled_claude()
    if cli is None:
        return fail(
            "the Claude Code CLI is not bundled here: install faea[agent] (claude-agent-sdk), or the CLI itself "
            "with `npm install -g @anthropic-ai/claude-code`"
        )
    os.execv(str(cli), [str(cli), *args.arguments])
    return 0  # not reached: exec replaced this process


def add_claude_command(sub: argparse._SubParsersAction) -> None:
    claude = sub.add_parser(
        "claude",
        help="run the Claude Code CLI bundled with the Claude Agent SDK (e.g. faea claude mcp list)",
        prefix_chars="\0",  # every argument goes to claude as it is, --flags included
    )
    claude.add_argument("arguments", nargs=argparse.REMAINDER, help="the CLI's own arguments")
    claude.set_defaults(func=cmd_claude)
