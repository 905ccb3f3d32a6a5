"""`faea report`: every run the batch asked for in the denominator, spread across seeds, plots, a page that renders."""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
from pathlib import Path

import anyio
import numpy as np
import pytest

from faea.launcher.report import MANIFEST, mean_ci95, write_report
from faea.launcher.run import RunRequest, run_task, task_folder
from faea.server.files import write_json
from tests.conftest import faea_command, skip_unless_installed


@pytest.fixture(scope="module")
def batch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fake batch: pick-place solved on seeds 0 and 1, reach solved on seed 0, interrupted on seed 1,
    never started on seed 2, and fail-start errored (its simulator cannot be built)."""
    root = tmp_path_factory.mktemp("batch")
    for task, seed in (("pick-place", 0), ("pick-place", 1), ("reach", 0), ("fail-start", 0)):
        request = RunRequest("fake", task, seed, agent="scripted")
        anyio.run(lambda r=request: run_task(r, task_folder(root, r), on_notice=lambda _: None))
    interrupted = root / "fake" / "reach" / "seed-1.interrupted-20260101-000000"
    shutil.copytree(root / "fake" / "reach" / "seed-0", interrupted)
    meta = json.loads((interrupted / "meta.json").read_text())
    write_json(interrupted / "meta.json", {**meta, "finished": False, "stop_reason": "interrupted", "success": False})
    manifest = {
        "benchmark": "fake",
        "tasks": ["pick-place", "reach", "fail-start"],
        "seeds": [0, 1, 2],
        "agent": "scripted",
        "prompt": "baseline",
        "limits": {"max_turns": 200, "time_limit_s": 1800.0},
        "commit": "abc123",
    }
    write_json(root / MANIFEST, manifest)
    return root


def test_the_denominator_holds_every_run_asked_for(batch: Path):
    written = write_report(batch)
    rows = list(csv.DictReader(written["runs_csv"].open()))
    assert len(rows) == 9, "3 tasks x 3 seeds, whether they ran or not"
    status = {(r["task"], r["seed"]): r["status"] for r in rows}
    assert status[("pick-place", "0")] == status[("pick-place", "1")] == status[("reach", "0")] == "solved"
    assert status[("fail-start", "0")] == "errored" and status[("reach", "1")] == "unfinished"
    assert status[("reach", "2")] == "not_started"
    summary = {r["category"]: r for r in csv.DictReader(written["summary_csv"].open())}
    everything = summary["all"]
    assert everything["runs"] == "9" and everything["solved"] == "3" and everything["success_rate"] == "0.333"
    assert everything["errored"] == "1" and everything["unfinished"] == "5" and everything["tasks"] == "3"
    assert summary["fake"]["runs"] == "6" and summary["faults"]["runs"] == "3"
    # Spread across seeds: seed 0 solved 2/3, seed 1 1/3, seed 2 0/3.
    mean, ci = mean_ci95([2 / 3, 1 / 3, 0.0])
    assert float(everything["success_rate_seed_mean"]) == pytest.approx(mean, abs=1e-3)
    assert float(everything["success_rate_seed_ci95"]) == pytest.approx(ci, abs=1e-3) and ci > 0
    markdown = written["markdown"].read_text()
    assert "| agent" not in markdown and "- **agent**: scripted" in markdown and "- **commit**: abc123" in markdown
    assert "## Runs that did not succeed (6)" in markdown and "seed-1.interrupted-20260101-000000" in markdown


def test_mean_ci95_is_student_t():
    mean, half = mean_ci95([0.0, 1.0])
    assert mean == 0.5 and half == pytest.approx(12.706 * np.std([0.0, 1.0], ddof=1) / np.sqrt(2))
    assert mean_ci95([0.4]) == (0.4, None) and mean_ci95([]) == (None, None)


def test_report_command_writes_a_page_with_every_image(batch: Path):
    done = subprocess.run(faea_command("report", str(batch)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "| all | 9 | 3 | 3 | 3 |" in done.stdout
    page = (batch / "report" / "report.html").read_text()
    images = re.findall(r"<img src='([^']+)'", page)
    # The scripted agent has no turns or tokens: those plots are left out, not drawn empty.
    assert images == [
        "success_by_category.png",
        "tries_to_success.png",
        "tool_calls_per_task.png",
        "minutes_per_task.png",
    ]
    for name in images:
        data = (batch / "report" / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 5000, name
    # Readable column names; each row links its run, and shows the run's video.
    assert "± 95 % CI (seeds)" in page and "success_rate_seed_ci95" not in page
    links = re.findall(r"<a href='([^']+)'>seed-0</a>", page)
    assert links and all((batch / "report" / link / "meta.json").exists() for link in links)
    assert "<video src='../fake/pick-place/seed-0/video.mp4'" in page


def test_the_page_renders_in_headless_chromium(batch: Path, tmp_path: Path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        skip_unless_installed("Chromium renders the report page: apt-get install chromium (make install does)")
    write_report(batch)
    shot = tmp_path / "page.png"
    done = subprocess.run(
        [
            chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=1280,3000",
            f"--screenshot={shot}", (batch / "report" / "report.html").as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )  # fmt: skip
    assert done.returncode == 0 and shot.exists(), done.stderr[-2000:]
    from matplotlib.image import imread

    pixels = (imread(shot)[..., :3] * 255).round().astype(int)
    # The success bars' green (#55A868) is on the page only if the plot image loaded and drew.
    green = np.all(np.abs(pixels - [0x55, 0xA8, 0x68]) <= 2, axis=-1).sum()
    assert green > 500, f"only {green} pixels of the plot's green: the images did not render"


def test_a_hostile_batch_folder_makes_a_report_that_is_inert_and_bounded(tmp_path: Path):
    """Folder names and meta.json values are input: they are escaped, cut, and never crash the report."""
    root = tmp_path / "batch"
    hostile = {
        "finished": True,
        "success": False,
        "stop_reason": "<script>alert(1)</script>" + "x" * (20 << 20),
        "agent": '=HYPERLINK("http://example.com","click")',
        "tool_calls": "many",
        "wall_s": [1, 2],
    }
    for task in (r"$\undefinedcommand{x}$", "plain"):
        write_json(root / "fake" / task / "seed-0" / "meta.json", hostile)
    manifest = {"benchmark": "fake", "tasks": [r"$\undefinedcommand{x}$", "plain"], "seeds": [0]}
    write_json(root / MANIFEST, {**manifest, "limits": ["max_turns", 200]})
    written = write_report(root)
    page, markdown = written["html"].read_text(), written["markdown"].read_text()
    assert len(page) < 1_000_000 and len(markdown) < 1_000_000, "a 20 MB stop_reason is cut"
    assert "<script>" not in page and "<script>" not in markdown and "&lt;script&gt;" in markdown
    rows = list(csv.DictReader(written["runs_csv"].open()))
    assert {r["agent"] for r in rows} == {'\'=HYPERLINK("http://example.com","click")'}, "no formula in the CSV"
    assert {r["tool_calls"] for r in rows} == {""} and {r["minutes"] for r in rows} == {""}


def test_the_report_counts_exactly_the_runs_its_batch_planned(batch: Path, tmp_path: Path):
    mixed = tmp_path / "mixed"
    shutil.copytree(batch, mixed)
    stray = mixed / "fake" / "pick-place" / "seed-7"  # another batch's run in the same folder
    shutil.copytree(batch / "fake" / "pick-place" / "seed-0", stray)
    shutil.copytree(batch / "fake" / "pick-place" / "seed-0", mixed / "metaworld" / "pick-place-v3" / "seed-0")
    rows = list(csv.DictReader(write_report(mixed)["runs_csv"].open()))
    assert (
        len(rows) == 9 and {r["seed"] for r in rows} == {"0", "1", "2"} and {r["benchmark"] for r in rows} == {"fake"}
    )


def test_report_refuses_a_folder_that_is_not_a_batch(batch: Path):
    run = batch / "fake" / "pick-place" / "seed-0"
    done = subprocess.run(faea_command("report", str(run)), capture_output=True, text=True)
    assert done.returncode == 2 and "is a session or run folder" in done.stderr and "faea replay" in done.stderr


def test_two_batches_compare_side_by_side(batch: Path, tmp_path: Path):
    other = tmp_path / "coached"
    shutil.copytree(batch, other)
    manifest = json.loads((other / MANIFEST).read_text())
    write_json(other / MANIFEST, {**manifest, "prompt": "coaching", "tools": "skills"})
    (other / "fake" / "reach" / "seed-1").mkdir(parents=True, exist_ok=True)
    meta = json.loads((other / "fake" / "reach" / "seed-0" / "meta.json").read_text())
    write_json(other / "fake" / "reach" / "seed-1" / "meta.json", meta)  # one more solved run here
    out = tmp_path / "compared"
    done = subprocess.run(
        faea_command("report", str(batch), str(other), "--out", str(out)), capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    markdown = (out / "comparison.md").read_text()
    assert f"|  | {batch.name} | coached |" in markdown
    assert "| prompt | baseline | coaching |" in markdown and "| tools | primitives | skills |" in markdown
    assert "| all | 33.3 % [12–65] (3/9) | 44.4 % [19–73] (4/9) |" in markdown, (
        "the rate, its Wilson interval, the counts"
    )
    rows = list(csv.DictReader((out / "comparison.csv").open()))
    everything = {r["batch"]: r for r in rows if r["suite"] == "all"}
    assert everything["coached"]["solved"] == "4" and float(everything[batch.name]["tool_calls_per_solved"]) > 0
    assert "<table>" in (out / "comparison.html").read_text()


def test_coached_runs_are_reported_apart_from_uncoached_ones(batch: Path, tmp_path: Path):
    # A run an operator steered with notes (the live view) is the paper's "coaching", not its baseline.
    copy = tmp_path / "coached"
    shutil.copytree(batch, copy)
    run = copy / "fake" / "pick-place" / "seed-1"
    write_json(run / "meta.json", {**json.loads((run / "meta.json").read_text()), "operator_notes": 2})
    write_report(copy)
    with (copy / "report" / "summary.csv").open() as handle:
        summary = {row["category"]: row for row in csv.DictReader(handle)}
    coached, uncoached = summary["all, coached (operator notes)"], summary["all, uncoached"]
    assert (coached["runs"], coached["solved"]) == ("1", "1")
    assert int(uncoached["runs"]) == int(summary["all"]["runs"]) - 1
    with (copy / "report" / "runs.csv").open() as handle:
        notes = {row["folder"]: row["operator_notes"] for row in csv.DictReader(handle)}
    assert notes[str(run)] == "2"
    write_report(batch)
    assert "coached" not in (batch / "report" / "summary.csv").read_text(), "no notes: no split"
