"""The results of a batch, as people read them: every run, every category, with spread across seeds.

`faea report BATCH_DIR` (and the end of every `faea batch`) reads the batch's run folders and
its manifest (``batch.json``, written when the batch starts: selection, agent, model, prompt,
limits, commit) and writes ``BATCH_DIR/report/``: ``runs.csv`` (one row per task × seed),
``summary.csv`` (per category), ``report.md`` and ``report.html`` (the header, both tables, the
failed runs, the plots as PNG; `faea.launcher.report_page`).

Every run the batch was asked for is in the denominator: a run that errored, stopped unfinished
(interrupted, crashed) or never started counts as a failure and is listed by name. Success means
what meta.json's ``success`` means: the server saw it and a replay reproduced it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import statistics
import subprocess
from collections import defaultdict
from pathlib import Path
from typing import Any

MANIFEST = "batch.json"
# Two-sided 95 % Student t quantiles by degrees of freedom (n - 1 seeds); beyond 30, the normal's.
_T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131]
_T95 += [2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042]

RUN_COLUMNS = [
    "benchmark", "task", "category", "seed", "status", "success", "stop_reason", "tries", "tries_to_success",
    "tool_calls", "tool_errors", "turns", "input_tokens", "output_tokens", "cost_usd", "minutes", "agent",
    "model", "prompt", "folder",
]  # fmt: skip
SUMMARY_COLUMNS = [
    "category", "runs", "tasks", "seeds", "solved", "failed", "errored", "unfinished", "success_rate",
    "success_rate_seed_mean", "success_rate_seed_ci95", "tries_to_success_mean", "tool_calls_per_run",
    "turns_per_run", "output_tokens_per_run", "cost_usd_per_run", "minutes_per_run",
]  # fmt: skip


def commit_of(folder: Path) -> str | None:
    """The git commit of the checkout holding `folder` (faea's source), or None outside one."""
    try:
        done = subprocess.run(
            ["git", "-C", str(folder), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        value = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return value if isinstance(value, dict) else None


def _status(meta: dict[str, Any] | None) -> str:
    if meta is None:
        return "not_started"
    if not meta.get("finished"):
        return "unfinished"
    if meta.get("success"):
        return "solved"
    return "errored" if str(meta.get("stop_reason", "")).startswith("error") else "failed"


def _run_folders(root: Path) -> dict[tuple[str, str, int], Path]:
    """(benchmark, task folder name, seed) -> the folder of the run that counts (the latest attempt)."""
    found: dict[tuple[str, str, int], Path] = {}
    for meta in sorted(root.glob("*/*/seed-*/meta.json")):
        folder = meta.parent
        name = folder.name.split(".interrupted-")[0]
        try:
            seed = int(name.removeprefix("seed-"))
        except ValueError:
            continue
        key = (folder.parent.parent.name, folder.parent.name, seed)
        # The rerun (seed-N) supersedes what was set aside (seed-N.interrupted-...).
        if key not in found or ".interrupted-" not in folder.name:
            found[key] = folder
    return found


def _categories(benchmark: str) -> dict[str, tuple[str, str]]:
    """Task folder name -> (task id, category), from the benchmark's catalogue when it loads here."""
    from faea.adapters.errors import FaeaError
    from faea.adapters.registry import get_benchmark

    try:
        tasks = get_benchmark(benchmark).tasks()
    except (FaeaError, ImportError):
        return {}
    return {t.id.replace("/", "_"): (t.id, t.suite) for t in tasks}


def _row(benchmark: str, task: str, category: str, seed: int, folder: Path | None) -> dict[str, Any]:
    meta = _read_json(folder / "meta.json") if folder is not None else None
    status = _status(meta)
    meta = meta or {}
    wall = meta.get("wall_s")
    return {
        "benchmark": benchmark,
        "task": task,
        "category": category,
        "seed": seed,
        "status": status,
        "success": int(status == "solved"),
        "stop_reason": meta.get("stop_reason", "never started" if status == "not_started" else None),
        "tries": meta.get("num_tries"),
        "tries_to_success": meta.get("tries_to_success") if status == "solved" else None,
        "tool_calls": meta.get("tool_calls"),
        "tool_errors": meta.get("tool_errors"),
        "turns": meta.get("turns"),
        "input_tokens": meta.get("input_tokens"),
        "output_tokens": meta.get("output_tokens"),
        "cost_usd": meta.get("cost_usd"),
        "minutes": round(wall / 60, 3) if isinstance(wall, int | float) else None,
        "agent": meta.get("agent"),
        "model": meta.get("model"),
        "prompt": meta.get("prompt"),
        "folder": str(folder) if folder is not None else "",
    }


def collect_runs(root: Path, manifest: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """One row per run: every task × seed the manifest asked for, plus any other run folder found."""
    found = _run_folders(root)
    wanted: list[tuple[str, str, int]] = []
    if manifest:
        benchmark = manifest["benchmark"]
        wanted = [(benchmark, t.replace("/", "_"), s) for t in manifest["tasks"] for s in manifest["seeds"]]
    keys = list(dict.fromkeys([*wanted, *sorted(found)]))
    catalogues: dict[str, dict[str, tuple[str, str]]] = {}
    rows = []
    for benchmark, task_name, seed in keys:
        catalogue = catalogues.setdefault(benchmark, _categories(benchmark))
        task, category = catalogue.get(task_name, (task_name, "unknown"))
        rows.append(_row(benchmark, task, category, seed, found.get((benchmark, task_name, seed))))
    return rows


def mean_ci95(values: list[float]) -> tuple[float | None, float | None]:
    """Mean and the half-width of its 95 % confidence interval (Student t); None where undefined."""
    if not values:
        return None, None
    mean = statistics.mean(values)
    if len(values) < 2:
        return mean, None
    t = _T95[len(values) - 2] if len(values) - 2 < len(_T95) else 1.960
    return mean, t * statistics.stdev(values) / math.sqrt(len(values))


def _mean(rows: list[dict[str, Any]], key: str, digits: int = 2) -> float | None:
    values = [r[key] for r in rows if isinstance(r.get(key), int | float)]
    return round(statistics.mean(values), digits) if values else None


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per category, then ``all``: counts, success rate over every run, and its spread across seeds."""
    by_category: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        by_category[row["category"]].append(row)
    summary = []
    for category, group in [*sorted(by_category.items()), ("all", rows)]:
        if not group:
            continue
        per_seed: dict[int, list[int]] = defaultdict(list)
        for row in group:
            per_seed[row["seed"]].append(row["success"])
        seed_mean, seed_ci = mean_ci95([sum(v) / len(v) for v in per_seed.values()])
        solved = sum(r["success"] for r in group)
        summary.append(
            {
                "category": category,
                "runs": len(group),
                "tasks": len({r["task"] for r in group}),
                "seeds": len(per_seed),
                "solved": solved,
                "failed": sum(r["status"] == "failed" for r in group),
                "errored": sum(r["status"] == "errored" for r in group),
                "unfinished": sum(r["status"] in ("unfinished", "not_started") for r in group),
                "success_rate": round(solved / len(group), 3),
                "success_rate_seed_mean": None if seed_mean is None else round(seed_mean, 3),
                "success_rate_seed_ci95": None if seed_ci is None else round(seed_ci, 3),
                "tries_to_success_mean": _mean([r for r in group if r["success"]], "tries_to_success"),
                "tool_calls_per_run": _mean(group, "tool_calls", 1),
                "turns_per_run": _mean(group, "turns", 1),
                "output_tokens_per_run": _mean(group, "output_tokens", 0),
                "cost_usd_per_run": _mean(group, "cost_usd", 4),
                "minutes_per_run": _mean(group, "minutes", 2),
            }
        )
    return summary


def header(rows: list[dict[str, Any]], manifest: dict[str, Any] | None, root: Path) -> dict[str, Any]:
    """Who ran what, under which limits, when, from which commit."""
    manifest = manifest or {}

    def seen(key: str) -> str:
        values = sorted({str(r[key]) for r in rows if r.get(key) is not None})
        return ", ".join(values) or "–"

    metas = [_read_json(Path(r["folder"]) / "meta.json") or {} for r in rows if r["folder"]]
    started = sorted(m["started_at"] for m in metas if m.get("started_at"))
    finished = sorted(m["finished_at"] for m in metas if m.get("finished_at"))
    return {
        "batch": str(root),
        "benchmark": manifest.get("benchmark") or seen("benchmark"),
        "agent": seen("agent"),
        "model": seen("model"),
        "prompt": seen("prompt"),
        "limits": manifest.get("limits", {}),
        "started": started[0] if started else manifest.get("started_at", "–"),
        "finished": finished[-1] if finished else "–",
        "commit": manifest.get("commit") or "–",
        "seeds": manifest.get("seeds") or sorted({r["seed"] for r in rows}),
    }


def to_csv(rows: list[dict[str, Any]], columns: list[str]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def write_report(root: Path, manifest: dict[str, Any] | None = None) -> dict[str, Path]:
    """Write ``root/report/`` (CSV, Markdown, HTML, PNG); returns the main paths."""
    from faea.launcher.report_page import render

    manifest = manifest or _read_json(root / MANIFEST)
    rows = collect_runs(root, manifest)
    summary = summarize(rows)
    folder = root / "report"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "runs.csv").write_text(to_csv(rows, RUN_COLUMNS))
    (folder / "summary.csv").write_text(to_csv(summary, SUMMARY_COLUMNS))
    pages = render(folder, header(rows, manifest, root), rows, summary)
    return {"runs_csv": folder / "runs.csv", "summary_csv": folder / "summary.csv", **pages}
