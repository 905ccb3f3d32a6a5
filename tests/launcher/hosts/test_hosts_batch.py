"""`faea batch --agent claude/codex/gemini`: one batch per host (each with its report), compared in one
report; the three real CLIs run offline against fakes of their own model APIs (the model is the only mock)."""

from __future__ import annotations

import csv
import json
import subprocess
from contextlib import ExitStack
from pathlib import Path

from faea.launcher.offline.conversations import EachConversation
from faea.launcher.offline.hosts import all_hosts
from tests.conftest import faea_command

AGENTS = ["claude", "codex", "gemini"]


def test_a_batch_over_three_hosts_compares_them_in_one_report(tmp_path: Path):
    models = {host: EachConversation() for host in AGENTS}
    out = tmp_path / "batch"
    with ExitStack() as fakes:
        _, proxy, env = all_hosts(fakes, models, tmp_path / "home")
        command = faea_command("batch", "--benchmark", "fake", "--tasks", "pick-place", "--seeds", "0")
        command += ["--agent", "claude/codex/gemini", "--model", "fake-model", "--parallel", "1", "--out", str(out)]
        done = subprocess.run(command, capture_output=True, text=True, timeout=600, env=env, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "faea: 1 tasks x 1 seeds at 3 settings" in done.stderr and "the agents compared in" in done.stderr
    assert "Codex CLI reports no cost: --max-budget is not enforced" in done.stderr
    for host in AGENTS:
        manifest = json.loads((out / f"agent-{host}" / "batch.json").read_text())
        assert manifest["agent"] == host and manifest["model"] == "fake-model"
        meta = json.loads((out / f"agent-{host}" / "fake" / "pick-place" / "seed-0" / "meta.json").read_text())
        assert meta["agent"] == host and meta["success"] and meta["replay_success"], (host, meta["stop_reason"])
        assert meta["models_used"] == ["fake-model"] and meta["host_version"]
        assert (out / f"agent-{host}" / "report" / "report.html").exists()
        assert [task for _, task, _ in models[host].conversations] == ["pick-place"]
    markdown = (out / "comparison.md").read_text()
    assert "| agent | claude | codex | gemini |" in markdown and "Warning" not in markdown
    assert "| pick-place | 1/1 (1 try) | 1/1 (1 try) | 1/1 (1 try) |" in markdown
    rows = {r["agent"]: r for r in csv.DictReader((out / "comparison.csv").open()) if r["suite"] == "all"}
    assert rows["claude"]["cost_reported"] == "True" and float(rows["claude"]["cost_usd_per_solved"]) > 0
    assert rows["codex"]["cost_reported"] == rows["gemini"]["cost_reported"] == "False"
    assert all(float(rows[h]["input_tokens_per_solved"]) > 0 for h in AGENTS)
    assert proxy.attempts == []
