"""What the host tests share: each host's fake model API, the environment that points its real CLI at
it (isolated homes, no credentials of the machine), a run through `faea run`'s code path with the CLI
under strace, and the checks every run must pass (nothing off the machine, nothing left running).

The only mock is the model itself, which cannot run here: the CLIs, the server and the simulators are real.
"""

from __future__ import annotations

import json
import os
import subprocess
from contextlib import ExitStack
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from faea.launcher.offline.gemini import FakeGeminiAPI
from faea.launcher.offline.messages import FakeMessagesAPI, RecordingProxy, ScriptedModel, offline_env
from faea.launcher.offline.network import off_machine, traced_hosts
from faea.launcher.offline.responses import FakeResponsesAPI
from faea.launcher.run import RunRequest, run_task
from faea.server.worker.pool import WorkerPool

FAKES = {"claude": FakeMessagesAPI, "codex": FakeResponsesAPI, "gemini": FakeGeminiAPI}
# The only POST each host's CLI may send: its model API.
MODEL_PATHS = {
    "claude": {"POST /v1/messages?beta=true"},
    "codex": {"POST /v1/responses"},
    "gemini": {"POST /v1beta/models/fake-model:streamGenerateContent"},
}
CREDENTIALS = ("ANTHROPIC", "OPENAI", "CODEX", "GEMINI", "GOOGLE", "CLAUDE")


def host_env(host: str, home: Path, api: Any, proxy: RecordingProxy | None = None) -> dict[str, str]:
    """The variables that point `host`'s CLI at `api` with a home of its own."""
    home.mkdir(parents=True, exist_ok=True)
    if host == "claude":
        assert proxy is not None
        return offline_env(home, api, proxy)
    if host == "codex":
        (home / "codex").mkdir(exist_ok=True)
        return {
            "OPENAI_BASE_URL": f"{api.url}/v1",
            "OPENAI_API_KEY": "offline-test-key",
            "CODEX_HOME": str(home / "codex"),
            "HOME": str(home),
        }
    (home / "tmp").mkdir(exist_ok=True)  # the CLI's error reports (gemini-client-error-*.json) stay in its home
    return {
        "GOOGLE_GEMINI_BASE_URL": api.url,
        "GEMINI_API_KEY": "offline-test-key",
        "HOME": str(home),
        "TMPDIR": str(home / "tmp"),
    }


def all_hosts(
    fakes: ExitStack, models: dict[str, Any], home: Path
) -> tuple[dict[str, Any], RecordingProxy, dict[str, str]]:
    """Each host's fake API serving its model (entered on `fakes`), a recording proxy, and one environment
    that points every host's CLI at its fake (for a batch over the hosts)."""
    apis = {host: fakes.enter_context(FAKES[host](models[host])) for host in models}
    proxy = fakes.enter_context(RecordingProxy())
    env = clean_environ()
    for host in sorted(models, key=lambda h: h == "claude"):  # Claude's isolation (its HOME) last
        env |= host_env(host, home, apis[host], proxy)
    return apis, proxy, env


def clean_environ() -> dict[str, str]:
    """This process's environment without any credentials or endpoints of a model API."""
    return {k: v for k, v in os.environ.items() if not k.startswith(CREDENTIALS)}


@dataclass
class OfflineRun:
    meta: dict[str, Any]
    model: ScriptedModel
    api: Any
    folder: Path
    off_machine: list[tuple[str, int]]

    def normalized(self) -> list[dict[str, Any]]:
        lines = (self.folder / "transcript.normalized.jsonl").read_text().splitlines()
        return [json.loads(line) for line in lines]

    def server_calls(self) -> list[dict[str, Any]]:
        lines = (self.folder / "server" / "tool_calls.jsonl").read_text().splitlines()
        return [json.loads(line) for line in lines]


async def run_offline(
    host: str,
    model: ScriptedModel,
    scratch: Path,
    request: RunRequest,
    workers: WorkerPool | None = None,
    traced: bool = True,
) -> OfflineRun:
    """`request` run by `host`'s real CLI against `model` behind the host's own wire format; `traced`: the
    CLI under strace (killed, strace lets its tracee run on: untraced for the tests of a stop)."""
    log = scratch / "trace" / "net"
    log.parent.mkdir(parents=True, exist_ok=True)
    previous = os.environ.get("FAEA_HOSTS_DIR")
    if traced and host != "claude":
        os.environ["FAEA_HOSTS_DIR"] = str(traced_hosts(scratch / "hosts", log))
    try:
        with FAKES[host](model) as api, RecordingProxy() as proxy:
            env = host_env(host, scratch / "home", api, proxy)
            run = replace(request, agent=host, settings=replace(request.settings, env=env))
            meta = await run_task(run, scratch / "run", on_notice=lambda _: None, workers=workers)
        assert proxy.attempts == [], "nothing went through a proxy"
    finally:
        if previous is None:
            os.environ.pop("FAEA_HOSTS_DIR", None)
        else:
            os.environ["FAEA_HOSTS_DIR"] = previous
    return OfflineRun(meta, model, api, scratch / "run", off_machine(log))


def leftover_processes(folder: Path) -> list[str]:
    done = subprocess.run(["pgrep", "-af", "--", str(folder)], capture_output=True, text=True)
    return [line for line in done.stdout.splitlines() if "pgrep" not in line]
