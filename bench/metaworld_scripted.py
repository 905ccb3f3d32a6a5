"""The scripted agent over all 50 MetaWorld tasks (seed 0), each through `faea serve` over stdio.

Prints tasks solved and tool calls per solved task. Goal: >= 45/50.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import run_scripted, save, solved_summary

from faea.adapters.registry import get_benchmark


async def main(seed: int, limit: int | None) -> dict:
    tasks = [t for t in get_benchmark("metaworld").tasks()][:limit]
    started = time.perf_counter()
    rows = await run_scripted([("metaworld", t.id, seed) for t in tasks])
    for row, task in zip(rows, tasks, strict=True):
        row["category"] = task.suite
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
