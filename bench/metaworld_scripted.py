"""The scripted agent over all 50 MetaWorld tasks (seed 0), each through `faea serve` over stdio.

Prints tasks solved and tool calls per solved task. Goal: >= 45/50.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import save, solved_summary

from faea.adapters.registry import get_benchmark
from faea.launcher.scripted import solve_over_stdio


async def main(seed: int, limit: int | None) -> dict:
    tasks = [t for t in get_benchmark("metaworld").tasks()][:limit]
    rows = []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        for task in tasks:
            t0 = time.perf_counter()
            report = await solve_over_stdio("metaworld", task.id, seed=seed, out=Path(out), video=False)
            rows.append({**report, "category": task.suite, "seconds": round(time.perf_counter() - t0, 2)})
            mark = "ok " if report["success"] else "FAIL"
            print(f"{mark} {task.id:<28} tries={report['tries']} calls={report['tool_calls']}", flush=True)
    summary = {
        "seed": seed,
        **solved_summary(rows),
        "wall_seconds": round(time.perf_counter() - started, 1),
        "rows": rows,
    }
    print(
        f"\nMetaWorld scripted agent, seed {seed}: solved {summary['solved']}/{summary['runs']} "
        f"({summary['solved_first_try']} on the first try); tool calls per solved task: "
        f"mean {summary['tool_calls_per_solved_mean']}, median {summary['tool_calls_per_solved_median']}; "
        f"failed: {summary['failed'] or 'none'}; {summary['wall_seconds']} s"
    )
    save("metaworld_scripted", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--limit", type=int, help="only the first N tasks")
    args = parser.parse_args()
    anyio.run(main, args.seed, args.limit)
