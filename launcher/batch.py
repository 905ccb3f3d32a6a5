"""Many runs: a suite, a list or a glob of tasks, times seeds, N at a time, resumable.

Each task × seed runs into its own folder (`run.task_folder`). A folder whose meta.json says
``finished`` is skipped on the next invocation (resume); an unfinished one (interrupted, crashed)
is moved aside to ``<folder>.interrupted-<time>`` (kept, never deleted) and run again. The summary
is the paper's resources table, per category: tasks, success rate, cost/task, tokens/task,
turns/task, tries/task, time/task — as Markdown and CSV.

Where the runs execute is an engine's business (`faea.launcher.engines`: local warm workers by
default, or a Ray cluster); selection, resume, Ctrl-C, the folders and the summary are decided
here, once, for every engine.
"""

from __future__ import annotations

import csv
import fnmatch
import io
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from contextlib import AsyncExitStack
from dataclasses import replace
from pathlib import Path
from typing import Any

import anyio

from faea.adapters.base import TaskInfo
from faea.adapters.errors import FaeaError
from faea.adapters.registry import get_benchmark
from faea.launcher.engines import Engine, LocalEngine
from faea.launcher.run import RunRequest, describe_error, task_folder


class SelectionError(FaeaError):
    """A task selector that matches nothing; the message lists what would."""


def default_parallel() -> int:
    """One run per two cores: each run is a simulator process plus an agent process."""
    return max(1, (os.cpu_count() or 2) // 2)


def select_tasks(benchmark: str, selectors: list[str]) -> list[TaskInfo]:
    """Tasks matching any selector: ``all``, a suite/category name, a task id, or a glob of ids."""
    tasks = [t for t in get_benchmark(benchmark).tasks() if t.suite != "faults"]
    suites = sorted({t.suite for t in tasks})
    chosen: dict[str, TaskInfo] = {}
    for selector in selectors:
        if selector == "all":
            matched = tasks
        elif selector in suites:
            matched = [t for t in tasks if t.suite == selector]
        else:
            matched = [t for t in tasks if fnmatch.fnmatchcase(t.id, selector)]
        if not matched:
            raise SelectionError(
                f"{selector!r} matches no {benchmark} task; use 'all', a suite ({', '.join(suites)}), "
                f"a task id or a glob (see `faea tasks --benchmark {benchmark}`)"
            )
        chosen.update((t.id, t) for t in matched)
    return list(chosen.values())


def _finished_meta(folder: Path) -> dict[str, Any] | None:
    path = folder / "meta.json"
    if not path.exists():
        return None
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    return meta if meta.get("finished") else None


def _set_aside(folder: Path) -> Path | None:
    """Move an unfinished run out of the way (kept beside it), so the task can run again."""
    if not folder.exists() or not any(folder.iterdir()):
        return None
    aside = folder.with_name(f"{folder.name}.interrupted-{time.strftime('%Y%m%d-%H%M%S')}")
    folder.rename(aside)
    return aside


class Progress:
    """One line per finished run on stderr, with a bar: works in logs and on terminals alike."""

    def __init__(self, total: int, stream: Any = sys.stderr) -> None:
        self.total, self.done, self.ok = total, 0, 0
        self.stream = stream

    def update(self, label: str, meta: dict[str, Any], skipped: bool = False) -> None:
        self.done += 1
        self.ok += bool(meta.get("success"))
        width = 24
        filled = round(width * self.done / max(self.total, 1))
        status = "skip" if skipped else ("ok  " if meta.get("success") else "fail")
        why = "" if meta.get("success") or skipped else f" ({meta.get('stop_reason')})"
        print(
            f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} ok={self.ok} {status} {label}{why}",
            file=self.stream,
            flush=True,
        )


async def run_batch(
    template: RunRequest,
    tasks: list[TaskInfo],
    seeds: list[int],
    out_root: Path,
    parallel: int,
    progress: Progress | None = None,
    runner: Callable[..., Any] | None = None,
    engine: Engine | None = None,
) -> list[dict[str, Any]]:
    """Run every task × seed not already finished; returns the metas of all finished runs.

    `engine` runs them (entered by the caller); by default a `LocalEngine` of `parallel` warm
    workers, entered here. `runner` replaces `run_task` in that default engine.
    """
    async with AsyncExitStack() as stack:
        if engine is None:
            engine = await stack.enter_async_context(LocalEngine(parallel, runner=runner))
        return await _run_jobs(engine, template, tasks, seeds, out_root, progress)


async def _run_jobs(
    engine: Engine,
    template: RunRequest,
    tasks: list[TaskInfo],
    seeds: list[int],
    out_root: Path,
    progress: Progress | None,
) -> list[dict[str, Any]]:
    jobs = [(task, seed) for task in tasks for seed in seeds]
    progress = progress or Progress(len(jobs))
    limiter = anyio.CapacityLimiter(engine.capacity)
    results: list[dict[str, Any]] = []

    async def one(task: TaskInfo, seed: int) -> None:
        request = replace(template, task=task.id, seed=seed)
        folder = task_folder(out_root, request)
        label = f"{task.id} seed {seed}"
        done = _finished_meta(folder)
        if done is not None:
            results.append({**done, "category": task.suite})
            progress.update(label, done, skipped=True)
            return
        async with limiter:
            _set_aside(folder)
            try:
                meta = await engine.run(request, folder)
            except Exception as exc:  # one broken task must not stop the batch; meta.json says why
                meta = {"success": False, "stop_reason": f"error: {describe_error(exc)}"}
        results.append({**meta, "category": task.suite})
        progress.update(label, meta)

    async with anyio.create_task_group() as group:
        for task, seed in jobs:
            group.start_soon(one, task, seed)
    return results


def collect_finished(
    out_root: Path, template: RunRequest, tasks: list[TaskInfo], seeds: list[int]
) -> list[dict[str, Any]]:
    """The finished runs of this selection, read from disk (so an interrupted batch still summarizes)."""
    metas = []
    for task in tasks:
        for seed in seeds:
            meta = _finished_meta(task_folder(out_root, replace(template, task=task.id, seed=seed)))
            if meta is not None:
                metas.append({**meta, "category": task.suite})
    return metas


COLUMNS = [
    "category",
    "tasks",
    "success_rate",
    "cost_per_task_usd",
    "tokens_per_task",
    "turns_per_task",
    "tries_per_task",
    "minutes_per_task",
]


def summarize(metas: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The paper's per-category resources table (tokens = output tokens, as the paper reports)."""

    def mean(rows: list[dict[str, Any]], key: str) -> float | None:
        values = [r[key] for r in rows if r.get(key) is not None]
        return round(statistics.mean(values), 3) if values else None

    rows = []
    categories = sorted({m["category"] for m in metas})
    for category in [*categories, "all"]:
        group = metas if category == "all" else [m for m in metas if m["category"] == category]
        if not group:
            continue
        minutes = [m["wall_s"] / 60 for m in group if m.get("wall_s") is not None]
        rows.append(
            {
                "category": category,
                "tasks": len(group),
                "success_rate": round(sum(bool(m.get("success")) for m in group) / len(group), 3),
                "cost_per_task_usd": mean(group, "cost_usd"),
                "tokens_per_task": mean(group, "output_tokens"),
                "turns_per_task": mean(group, "turns"),
                "tries_per_task": mean(group, "num_tries"),
                "minutes_per_task": round(statistics.mean(minutes), 2) if minutes else None,
            }
        )
    return rows


def write_summary(rows: list[dict[str, Any]], out_root: Path, name: str) -> tuple[Path, Path]:
    out_root.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out_root / f"{name}.csv", out_root / f"{name}.md"
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    csv_path.write_text(buffer.getvalue())

    def cell(value: Any) -> str:
        return "–" if value is None else str(value)

    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(cell(row[c]) for c in COLUMNS) + " |" for row in rows]
    md_path.write_text("\n".join(lines) + "\n")
    return md_path, csv_path
