"""The scripted pick-and-place agent on the 10 libero_object tasks and robosuite Lift and Stack.

Each task runs through `faea serve` over stdio (a real MCP session with its own simulator
worker), seed 0 unless --seeds says more. Prints tasks solved and tool calls per solved task.
Goal (issue #3): >= 8/10 libero_object.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import run_scripted, save, solved_summary

TASKS = [("libero", f"libero_object/{i}") for i in range(10)] + [("robosuite", "Lift"), ("robosuite", "Stack")]


async def main(seeds: list[int]) -> dict:
    started = time.perf_counter()
    rows = await run_scripted([(benchmark, task, seed) for seed in seeds for benchmark, task in TASKS])
    summary = {
        "seeds": seeds,
        "libero_object": solved_summary([r for r in rows if r["benchmark"] == "libero"]),
        "robosuite": {task: solved_summary([r for r in rows if r["task"] == task]) for task in ("Lift", "Stack")},
        "wall_seconds": round(time.perf_counter() - started, 1),
        "rows": rows,
    }
    lo = summary["libero_object"]
    print(
        f"\nlibero_object: solved {lo['solved']}/{lo['runs']} ({lo['solved_first_try']} on the first try); "
        f"tool calls per solved task: mean {lo['tool_calls_per_solved_mean']}, "
        f"median {lo['tool_calls_per_solved_median']}; failed: {lo['failed'] or 'none'}"
    )
    for task, s in summary["robosuite"].items():
        print(
            f"robosuite {task}: solved {s['solved']}/{s['runs']}; tool calls per solved task: median "
            f"{s['tool_calls_per_solved_median']}"
        )
    print(f"{summary['wall_seconds']} s")
    save("libero_scripted", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = parser.parse_args()
    anyio.run(main, args.seeds)
