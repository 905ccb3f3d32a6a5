"""Proof that a host CLI sends nothing off the machine: run it under strace and read every address it
(and everything it starts: the MCP server, git, a shell) connects or sends to.

`traced_hosts` makes a folder for ``FAEA_HOSTS_DIR`` whose ``.bin/codex`` and ``.bin/gemini`` run the
project's CLIs under ``strace -f`` (seccomp-filtered to the socket calls, so the rest runs at full
speed); `addresses` reads the trace back. Not a mock: the real CLIs run, traced.
"""

from __future__ import annotations

import re
from pathlib import Path

from faea.launcher.hosts.base import PROJECT_HOSTS_DIR

TRACED = "connect,sendto,sendmsg"
_INET = re.compile(
    r'sa_family=AF_INET6?, sin6?_port=htons\((\d+)\),.*?(?:inet_addr\("([^"]+)"\)|inet_pton\(AF_INET6, "([^"]+)")'
)


def traced_hosts(folder: Path, log: Path) -> Path:
    """A hosts folder whose CLIs are the project's, under strace writing to `log` (one file per process)."""
    (folder / ".bin").mkdir(parents=True, exist_ok=True)
    for name in ("codex", "gemini"):
        real = PROJECT_HOSTS_DIR / ".bin" / name
        wrapper = folder / ".bin" / name
        wrapper.write_text(
            f'#!/bin/sh\nexec strace -f -qq --seccomp-bpf -e trace={TRACED} -e signal=none -ff -o "{log}" "{real}" "$@"\n'
        )
        wrapper.chmod(0o755)
    return folder


def addresses(log: Path) -> list[tuple[str, int]]:
    """Every (address, port) of an internet socket call in the traces of `log` (``log.<pid>`` files)."""
    found = []
    for trace in sorted(log.parent.glob(f"{log.name}.*")):
        for line in trace.read_text(errors="replace").splitlines():
            for port, v4, v6 in _INET.findall(line):
                found.append((v4 or v6, int(port)))
    return found


def off_machine(log: Path) -> list[tuple[str, int]]:
    """The addresses that are not loopback, and every DNS query (port 53) wherever it went."""
    return [
        (a, p) for a, p in addresses(log) if p == 53 or not (a.startswith("127.") or a in ("::1", "::ffff:127.0.0.1"))
    ]
