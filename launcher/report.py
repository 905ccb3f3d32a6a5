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
import math
import statistics
import subprocess
from collections import defaultdict
from pathlib import Path
from typing import Any

from faea.contract.errors import FaeaError
from faea.launcher.report_columns import RUN_COLUMNS, SUMMARY_COLUMNS, TASK_COLUMNS
from faea.server.files import RefusedFileError, UnreadableFileError, capped, read_json_object

MANIFEST = "batch.json"
# The paper's distinction: runs an operator steered with notes (the live view) apart from the rest.
COACHED, UNCOACHED = "all, coached (operator notes)", "all, uncoached"
# Two-sided 95 % Student t quantiles by degrees of freedom (n - 1 seeds); beyond 30, the normal's.
_T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131]
_T95 += [2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042]

TEXT_LIMIT = 300  # characters of any text from a run's meta.json that a report shows
_FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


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
        return read_json_object(path)
    except RefusedFileError:
        raise
    except UnreadableFileError:
        return None


def _status(meta: dict[str, Any] | None) -> str:
    if meta is None:
        return "not_started"
    if not meta.get("finished"):
        return "unfinished"
    if meta.get("success"):
        return "solved"
    return "errored" if str(meta.get("stop_reason", "")).startswith("error") else "failed"


def run_folders(root: Path) -> dict[tuple[str, str, int], Path]:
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
    from faea.adapters.registry import get_benchmark

    try:
        tasks = get_benchmark(benchmark).tasks()
    except (FaeaError, ImportError):
        return {}
    return {t.id.replace("/", "_"): (t.id, t.suite) for t in tasks}


def _number(value: Any) -> int | float | None:
    """A count or measure from a meta.json, or None when it is not a finite number."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return None
    return value


def _text(value: Any) -> str | None:
    """A string from a meta.json, cut to `TEXT_LIMIT` characters (None stays None)."""
    return None if value is None else capped(str(value), TEXT_LIMIT)


def _row(benchmark: str, task: str, category: str, seed: int, folder: Path | None) -> dict[str, Any]:
    meta = _read_json(folder / "meta.json") if folder is not None else None
    status = _status(meta)
    meta = meta or {}
    wall = _number(meta.get("wall_s"))
    return {
        "benchmark": _text(benchmark),
        "task": _text(task),
        "category": _text(category),
        "seed": seed,
        "status": status,
        "success": int(status == "solved"),
        "stop_reason": _text(meta.get("stop_reason", "never started" if status == "not_started" else None)),
        "tries": _number(meta.get("num_tries")),
        "tries_to_success": _number(meta.get("tries_to_success")) if status == "solved" else None,
        "tool_calls": _number(meta.get("tool_calls")),
        "operator_notes": _number(meta.get("operator_notes")),
        "tool_errors": _number(meta.get("tool_errors")),
        "turns": _number(meta.get("turns")),
        "input_tokens": _number(meta.get("input_tokens")),
        "output_tokens": _number(meta.get("output_tokens")),
        "cost_usd": _number(meta.get("cost_usd")),
        "minutes": round(wall / 60, 3) if wall is not None else None,
        "agent": _text(meta.get("agent")),
        "model": _text(meta.get("model")),
        "prompt": _text(meta.get("prompt")),
        "steps": _number(meta.get("steps")) if status == "solved" else None,  # control steps to success
        "folder": str(folder) if folder is not None else "",
    }


def collect_runs(root: Path, manifest: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """One row per run: exactly the tasks × seeds the manifest planned, whether they ran or not, and
    nothing else the folder holds; without a manifest, every run folder found."""
    found = run_folders(root)
    keys = planned_runs(manifest) if manifest else sorted(found)
    catalogues: dict[str, dict[str, tuple[str, str]]] = {}
    rows = []
    for benchmark, task_name, seed in keys:
        catalogue = catalogues.setdefault(benchmark, _categories(benchmark))
        task, category = catalogue.get(task_name, (task_name, "unknown"))
        rows.append(_row(benchmark, task, category, seed, found.get((benchmark, task_name, seed))))
    return rows


class ManifestError(FaeaError):
    """A batch.json that does not say what the batch planned; the message says what is wrong."""


def planned_runs(manifest: dict[str, Any]) -> list[tuple[str, str, int]]:
    """(benchmark, task folder name, seed) of every run a batch's manifest planned."""
    benchmark, tasks, seeds = manifest.get("benchmark"), manifest.get("tasks"), manifest.get("seeds")
    if not isinstance(benchmark, str) or not benchmark:
        raise ManifestError(f"{MANIFEST}: 'benchmark' must be a benchmark name")
    if not isinstance(tasks, list) or not all(isinstance(t, str) for t in tasks):
        raise ManifestError(f"{MANIFEST}: 'tasks' must be a list of task ids")
    if not isinstance(seeds, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise ManifestError(f"{MANIFEST}: 'seeds' must be a list of integers")
    return [(benchmark, t.replace("/", "_"), s) for t in tasks for s in seeds]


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
    coached = [r for r in rows if (r.get("operator_notes") or 0) > 0]
    apart = [(COACHED, coached), (UNCOACHED, [r for r in rows if r not in coached])] if coached else []
    for category, group in [*sorted(by_category.items()), ("all", rows), *apart]:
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
                "steps_to_success_median": _median([r for r in group if r["success"]], "steps"),
            }
        )
    return summary


def _median(rows: list[dict[str, Any]], key: str) -> float | None:
    values = [r[key] for r in rows if isinstance(r.get(key), int | float)]
    return statistics.median(values) if values else None


def summarize_tasks(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per task, in task order: the measures `summarize` gives per category."""
    per_task = summarize([{**row, "operator_notes": 0, "category": row["task"]} for row in rows])
    return [{"task": s.pop("category"), **s} for s in per_task if s["category"] != "all"]


def header(rows: list[dict[str, Any]], manifest: dict[str, Any] | None, root: Path) -> dict[str, Any]:
    """Who ran what, under which limits, when, from which commit."""
    manifest = manifest or {}

    def seen(key: str) -> str:
        values = sorted({str(r[key]) for r in rows if r.get(key) is not None})
        return ", ".join(values) or "–"

    metas = [_read_json(Path(r["folder"]) / "meta.json") or {} for r in rows if r["folder"]]
    started = sorted(str(m["started_at"]) for m in metas if m.get("started_at"))
    finished = sorted(str(m["finished_at"]) for m in metas if m.get("finished_at"))
    limits = manifest.get("limits")
    return {
        "batch": str(root),
        "benchmark": manifest.get("benchmark") or seen("benchmark"),
        "agent": seen("agent"),
        "model": seen("model"),
        "prompt": seen("prompt"),
        "tools": str(manifest.get("tools") or "primitives"),  # the server's tool tier (`--tools`)
        "limits": {_text(k): _text(v) for k, v in limits.items()} if isinstance(limits, dict) else {},
        "started": started[0] if started else manifest.get("started_at", "–"),
        "finished": finished[-1] if finished else "–",
        "commit": manifest.get("commit") or "–",
        "seeds": manifest.get("seeds") or sorted({r["seed"] for r in rows}),
    }


def to_csv(rows: list[dict[str, Any]], columns: list[str]) -> str:
    """CSV; a text cell a spreadsheet would run as a formula (``=HYPERLINK(...)``) is quoted with ``'``."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows({k: _inert(v) for k, v in row.items()} for row in rows)
    return buffer.getvalue()


def _inert(value: Any) -> Any:
    return f"'{value}" if isinstance(value, str) and value[:1] in _FORMULA_STARTS else value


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
    tasks = summarize_tasks(rows)
    (folder / "tasks.csv").write_text(to_csv(tasks, TASK_COLUMNS))
    pages = render(folder, header(rows, manifest, root), rows, summary, tasks)
    return {"runs_csv": folder / "runs.csv", "summary_csv": folder / "summary.csv", **pages}
