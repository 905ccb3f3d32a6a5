"""Shared helpers for the benchmarks: an MCP stdio client on `faea serve`, and timing."""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

from faea.server.files import write_json

RESULTS = Path(__file__).parent / "results"


def save(name: str, payload: dict[str, Any]) -> Path:
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    write_json(path, payload)
    return path


async def timed(fn: Callable[[], Awaitable[Any]], repeats: int) -> list[float]:
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        await fn()
        samples.append(time.perf_counter() - started)
    return samples


def median_ms(samples: list[float]) -> float:
    return round(statistics.median(samples) * 1000, 3)


def solved_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts over scripted-agent reports (`faea.launcher.scripted.solve`): solved, calls, steps."""
    solved = [r for r in rows if r["success"]]

    def stat(fn: Callable[[list[float]], float], key: str) -> float | None:
        return round(fn([r[key] for r in solved]), 1) if solved else None

    return {
        "runs": len(rows),
        "solved": len(solved),
        "solved_first_try": sum(r["tries"] == 1 for r in solved),
        "tool_calls_per_solved_mean": stat(statistics.mean, "tool_calls"),
        "tool_calls_per_solved_median": stat(statistics.median, "tool_calls"),
        "control_steps_per_solved_median": stat(statistics.median, "steps"),
        "failed": [f"{r['task']} (seed {r.get('seed', 0)})" for r in rows if not r["success"]],
    }


async def run_scripted(
    jobs: list[tuple[str, str, int]], serve: dict[str, Any] | None = None, **extra: Any
) -> list[dict[str, Any]]:
    """The scripted agent on each (benchmark, task, seed), each through its own `faea serve`
    over stdio (with the `serve` options of `agent_config.serve_args`: perturb, safety, ...);
    prints one line per run and returns the reports with seed, seconds and the session's
    meta.json (``meta``) added."""
    import tempfile

    from faea.launcher.scripted import solve_over_stdio

    rows = []
    with tempfile.TemporaryDirectory() as out:
        for benchmark, task, seed in jobs:
            started = time.perf_counter()
            before = set(Path(out).iterdir())
            report = await solve_over_stdio(benchmark, task, seed=seed, out=Path(out), video=False, **(serve or {}))
            (session,) = set(Path(out).iterdir()) - before
            meta = json.loads((session / "meta.json").read_text())
            rows.append(
                {**report, **extra, "seed": seed, "seconds": round(time.perf_counter() - started, 2), "meta": meta}
            )
            mark = "ok  " if report["success"] else "FAIL"
            print(
                f"{mark} {benchmark}/{task:<28} seed={seed} tries={report['tries']} calls={report['tool_calls']} "
                f"steps={report['steps']} {rows[-1]['seconds']} s",
                flush=True,
            )
    return rows
