"""`faea codex ARGS...` and `faea gemini ARGS...`: the project's pinned Codex CLI and Gemini CLI (``make
install`` puts them in tools/hosts/node_modules), run with the arguments as given, as `faea claude`
runs the Claude Code CLI the SDK bundles: ``faea codex mcp list``, ``faea gemini mcp list``.
"""

from __future__ import annotations

import argparse
import os

from faea.cli.arguments import fail
from faea.contract.errors import FaeaError


def cmd_host(args: argparse.Namespace) -> int:
    from faea.launcher.hosts import get_host

    try:
        cli = get_host(args.host).executable()
    except FaeaError as exc:
        return fail(str(exc))
    os.execv(str(cli), [str(cli), *args.arguments])
    return 0  # not reached: exec replaced this process


def add_host_commands(sub: argparse._SubParsersAction) -> None:
    for name, label in (("codex", "OpenAI's Codex CLI"), ("gemini", "Google's Gemini CLI")):
        host = sub.add_parser(
            name,
            help=f"run the project's pinned {label} (e.g. faea {name} mcp list)",
            prefix_chars="\0",  # every argument goes to the CLI as it is, --flags included
        )
        host.add_argument("arguments", nargs=argparse.REMAINDER, help="the CLI's own arguments")
        host.set_defaults(func=cmd_host, host=name)
