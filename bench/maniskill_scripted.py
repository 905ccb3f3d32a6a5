"""The scripted agent on ManiSkill3 PickCube, PushCube and StackCube, 5 seeds each (the paper's
protocol), each episode through its own `faea serve` over stdio. Goal: 15/15.

Prints successes and tool calls per solved episode; writes bench/results/maniskill_scripted.json.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import run_scripted, save, solved_summary

TASKS = ["PickCube-v1", "PushCube-v1", "StackCube-v1"]


async def main(seeds: list[int]) -> dict:
    started = time.perf_counter()
    rows = await run_scripted([("maniskill", task, seed) for task in TASKS for seed in seeds])
    solved = [r for r in rows if r["success"]]
    per_task = {
        task: {
            "solved": sum(r["success"] for r in rows if r["task"] == task),
            "episodes": sum(r["task"] == task for r in rows),
            "tool_calls_mean": round(statistics.mean(r["tool_calls"] for r in solved if r["task"] == task), 1)
            if any(r["task"] == task for r in solved)
            else None,
        }
        for task in TASKS
    }
    summary = {
        "seeds": seeds,
        **solved_summary(rows),
        "per_task": per_task,
        "wall_seconds": round(time.perf_counter() - started, 1),
        "rows": rows,
    }
    print(
        f"\nManiSkill scripted agent, seeds {seeds}: solved {summary['solved']}/{summary['runs']} "
        f"({summary['solved_first_try']} on the first try); tool calls per solved episode: mean "
        f"{summary['tool_calls_per_solved_mean']}, median {summary['tool_calls_per_solved_median']} "
        f"(video off); per task: "
        + ", ".join(f"{t} {v['solved']}/{v['episodes']} ({v['tool_calls_mean']} calls)" for t, v in per_task.items())
        + f"; failed: {summary['failed'] or 'none'}; {summary['wall_seconds']} s"
    )
    save("maniskill_scripted", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated episode seeds")
    args = parser.parse_args()
    anyio.run(main, [int(s) for s in args.seeds.split(",")])
