"""Many runs: a suite, a list or a glob of tasks, times seeds, N at a time, resumable.

Each task × seed runs into its own folder (`run.task_folder`). A folder whose meta.json says
``finished`` is skipped on the next invocation (resume); an unfinished one (interrupted, crashed)
is moved aside to ``<folder>.interrupted-<time>`` (kept, never deleted) and run again. The results
are summarized by `faea.launcher.report` (every run in the denominator, spread across seeds, plots).

Where the runs execute is an engine's business (`faea.launcher.engines`: local warm workers by
default, or a Ray cluster); selection, resume, Ctrl-C and the folders are decided here, once, for
every engine.
"""

from __future__ import annotations

import fnmatch
import os
import sys
import time
from collections.abc import Callable
from contextlib import AsyncExitStack
from dataclasses import replace
from pathlib import Path
from typing import Any

import anyio

from faea.adapters.base import TaskInfo
from faea.adapters.registry import get_benchmark
from faea.contract.errors import FaeaError
from faea.launcher.engines import Engine, LocalEngine
from faea.launcher.run import RunRequest, describe_error, task_folder
from faea.server.files import RefusedFileError, UnreadableFileError, read_json_object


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
        meta = read_json_object(path)
    except RefusedFileError:
        raise
    except UnreadableFileError:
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
    """One line per finished run on stderr, with a bar, elapsed time and ETA: works in logs and on terminals alike."""

    def __init__(self, total: int, stream: Any = sys.stderr) -> None:
        self.total, self.done, self.ok = total, 0, 0
        self.stream = stream
        self.started = time.monotonic()

    def update(self, label: str, meta: dict[str, Any], skipped: bool = False) -> None:
        from tqdm import tqdm

        self.done += 1
        self.ok += bool(meta.get("success"))
        status = "skip" if skipped else ("ok  " if meta.get("success") else "fail")
        why = "" if meta.get("success") or skipped else f" ({meta.get('stop_reason')})"
        bar = tqdm.format_meter(self.done, self.total, time.monotonic() - self.started, ncols=60, unit="run")
        print(f"{bar} ok={self.ok} {status} {label}{why}", file=self.stream, flush=True)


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
