"""The `faea` command: serve a task over MCP, list tasks, replay, check adapters; run agents; export and report."""

from __future__ import annotations

import argparse
import os
import sys

from faea.cli.agent_commands import add_agent_commands
from faea.cli.arguments import fail
from faea.cli.batch_commands import add_batch_command
from faea.cli.claude_command import add_claude_command
from faea.cli.data_commands import add_data_commands
from faea.cli.eval_commands import add_eval_command
from faea.cli.host_commands import add_host_commands
from faea.cli.server_commands import add_server_commands
from faea.cli.view_commands import add_view_commands
from faea.contract.errors import FaeaError


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("faea")
    except PackageNotFoundError:
        return "0+unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="faea", description=__doc__)
    parser.add_argument("--version", action="version", version=f"faea {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    add_server_commands(sub)
    add_agent_commands(sub)
    add_batch_command(sub)
    add_data_commands(sub)
    add_eval_command(sub)
    add_claude_command(sub)
    add_host_commands(sub)
    add_view_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except FaeaError as exc:  # every error meant for a person: its message says what to do
        return fail(str(exc))
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Output piped into `head` and the like: end quietly, as other command-line tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
