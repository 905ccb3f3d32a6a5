"""`faea report A B`: batches compared on the runs they share, per suite and per task, in seconds, with
a warning when their plans differ. The batch folders are written here as `faea batch` leaves them
(batch.json, BENCHMARK/TASK/seed-N/meta.json); `faea batch` itself is tested in tests/cli."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import pytest

from faea.launcher.compare import NothingInCommonError
from faea.launcher.compare_page import write_comparison
from faea.server.files import write_json
from tests.conftest import faea_command

HOSTS = {  # agent -> what its runs' meta.json says of the host
    "claude": {"host_version": "2.1.346", "models_used": ["claude-x"], "cost_usd": 0.02, "cost_reported": True},
    "codex": {"host_version": "0.169.0", "models_used": ["gpt-x"], "cost_usd": None, "cost_reported": False},
}


def make_batch(folder: Path, agent: str, tasks: list[str], seeds: list[int], solved: set[tuple[str, int]]) -> Path:
    write_json(folder / "batch.json", {"benchmark": "fake", "tasks": tasks, "seeds": seeds, "agent": agent})
    for task in tasks:
        for seed in seeds:
            success = (task, seed) in solved
            meta = {
                "benchmark": "fake",
                "task": task,
                "seed": seed,
                "agent": agent,
                "model": HOSTS[agent]["models_used"][0],
                **HOSTS[agent],
                "finished": True,
                "success": success,
                "stop_reason": "finished",
                "num_tries": 1 if success else 3,
                "tries_to_success": 1 if success else None,
                "tool_calls": 10 + seed,
                "turns": 11 + seed,
                "input_tokens": 1000,
                "output_tokens": 200,
                "wall_s": 12.5 + seed,
            }
            write_json(folder / "fake" / task / f"seed-{seed}" / "meta.json", meta)
    return folder


def table(markdown: str, title: str) -> list[list[str]]:
    lines = markdown.split(f"## {title}")[1].split("\n\n")[1].splitlines()[2:]
    return [[cell.strip() for cell in line.strip("|").split("|")] for line in lines]


def test_batches_of_different_plans_are_compared_on_the_runs_they_share_with_a_warning(tmp_path: Path):
    both = {("pick-place", 0), ("pick-place", 1), ("reach", 0)}
    a = make_batch(tmp_path / "agent-claude", "claude", ["pick-place", "reach"], [0, 1], both)
    b = make_batch(tmp_path / "agent-codex", "codex", ["pick-place"], [0, 1, 2], {("pick-place", 0)})
    written = write_comparison([a, b], tmp_path / "out")
    markdown = written["markdown"].read_text()
    assert "**Warning:** The batches differ in their tasks or seeds" in markdown
    assert "agent-claude: 4 runs; tasks the others lack: reach" in markdown
    assert "agent-codex: 3 runs; seeds the others lack: 2" in markdown
    assert "compared on the 2 runs they all planned" in markdown
    assert '<p class="warning"><b>Warning:</b> The batches differ' in written["html"].read_text()
    success = {row[0]: row[1:] for row in table(markdown, "Success rate by suite")}
    assert success["all"] == ["100.0 % [34–100] (2/2)", "50.0 % [10–90] (1/2)"], "only pick-place seeds 0 and 1"
    by_task = table(markdown, "Success by task")
    assert by_task == [["pick-place", "2/2 (1 try)", "1/2 (1 try)"]], "the task only one batch planned is left out"
    tasks = list(csv.DictReader(written["tasks_csv"].open()))
    assert [(t["batch"], t["seeds"], t["solved"]) for t in tasks] == [
        ("agent-claude", "0, 1", "2"),
        ("agent-codex", "0, 1", "1"),
    ]

    everything = write_comparison([a, b], tmp_path / "all", all_runs=True)["markdown"].read_text()
    assert "each compared on its own runs (--all-runs)" in everything
    success = {row[0]: row[1:] for row in table(everything, "Success rate by suite")}
    assert success["all"] == ["75.0 % [30–95] (3/4)", "33.3 % [6–79] (1/3)"]
    assert ["reach", "1/2 (1 try)", "–"] in table(everything, "Success by task")


def test_the_costs_are_per_host_in_seconds_and_a_cost_no_host_reported_says_so(tmp_path: Path):
    a = make_batch(tmp_path / "agent-claude", "claude", ["pick-place"], [0, 1], {("pick-place", 0), ("pick-place", 1)})
    b = make_batch(tmp_path / "agent-codex", "codex", ["pick-place"], [0, 1], {("pick-place", 1)})
    written = write_comparison([a, b], tmp_path / "out")
    markdown = written["markdown"].read_text()
    assert "Warning" not in markdown, "the same plan: nothing to warn about"
    settings = {row[0]: row[1:] for row in table(markdown, "Batches")}
    assert settings["agent"] == ["claude", "codex"] and settings["host version"] == ["2.1.346", "0.169.0"]
    assert settings["model"] == ["claude-x", "gpt-x"]
    costs = {row[0]: row[1:] for row in table(markdown, "all: per solved run")}
    assert costs["seconds / solved"] == ["13", "13.5"], "wall seconds (12.5 + seed), not minutes"
    assert costs["USD / solved"] == ["0.02", "not reported"]
    assert costs["input tokens / solved"] == ["1000", "1000"] and costs["tries / solved"] == ["1", "1"]
    assert costs["turns / solved"] == ["11.5", "12"]
    rows = {r["batch"]: r for r in csv.DictReader(written["csv"].open()) if r["suite"] == "all"}
    assert rows["agent-codex"]["cost_reported"] == "False" and rows["agent-codex"]["seconds_per_solved"] == "13.5"
    assert rows["agent-claude"]["host_version"] == "2.1.346"


def test_batches_that_share_no_run_are_refused_with_what_to_do(tmp_path: Path):
    a = make_batch(tmp_path / "a", "claude", ["pick-place"], [0], set())
    b = make_batch(tmp_path / "b", "codex", ["reach"], [0], set())
    with pytest.raises(NothingInCommonError, match="--all-runs"):
        write_comparison([a, b], tmp_path / "out")
    done = subprocess.run(
        faea_command("report", str(a), str(b), "--all-runs", "--out", str(tmp_path / "out")),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "pick-place" in (tmp_path / "out" / "comparison.md").read_text()
    done = subprocess.run(faea_command("report", str(a), str(b)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "share no run" in done.stderr
