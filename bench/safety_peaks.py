"""What the safety supervisor sees in ordinary runs: the largest end-effector speed, contact force and
table/fixture force per scripted run, with limits too high to trip (the supervisor only watches).

These peaks set `faea.adapters.safety.DEFAULT_LIMITS` (`--safety on`): each default must sit above
every peak here, so that the defaults stop slams, not the scripted agents' own pick-and-places.
Prints the peaks per benchmark and how many runs the defaults would have stopped.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import run_scripted, save

from faea.adapters.registry import get_benchmark
from faea.adapters.safety import DEFAULT_LIMITS

WATCH = "speed=1000,force=1e9,collision=1e9"
JOBS = {
    "metaworld": None,  # every task, seed 0
    "libero": [f"libero_object/{i}" for i in range(10)],
    "robosuite": ["Lift", "Stack"],
    "maniskill": ["PickCube-v1", "PushCube-v1", "StackCube-v1"],
}


async def main(benchmarks: list[str]) -> dict:
    started = time.perf_counter()
    jobs = []
    for benchmark in benchmarks:
        tasks = JOBS[benchmark] or [t.id for t in get_benchmark(benchmark).tasks()]
        jobs += [(benchmark, task, 0) for task in tasks]
    rows = await run_scripted(jobs, serve={"safety": WATCH})
    summary: dict = {"defaults": DEFAULT_LIMITS.describe(), "benchmarks": {}}
    for benchmark in benchmarks:
        runs = [r for r in rows if r["benchmark"] == benchmark]
        peaks = [r["meta"]["safety"]["peaks"] for r in runs]
        worst = {k: max(p.get(k, 0.0) for p in peaks) for k in ("speed", "force", "collision")}
        tripped = [
            r["task"]
            for r, p in zip(runs, peaks, strict=True)
            if any(p.get(k, 0.0) > v for k, v in DEFAULT_LIMITS.describe().items())
        ]
        where = {k: max(runs, key=lambda r, k=k: r["meta"]["safety"]["peaks"].get(k, 0.0))["task"] for k in worst}
        summary["benchmarks"][benchmark] = {
            "runs": len(runs),
            "solved": sum(r["success"] for r in runs),
            "peaks": {k: round(v, 2) for k, v in worst.items()},
            "peak_task": where,
            "stopped_by_defaults": tripped,
        }
        print(
            f"{benchmark}: {len(runs)} runs; peaks speed {worst['speed']:.2f} m/s ({where['speed']}), force "
            f"{worst['force']:.1f} N ({where['force']}), collision {worst['collision']:.1f} N ({where['collision']}); "
            f"the defaults {DEFAULT_LIMITS.describe()} would stop {len(tripped)}: {tripped or 'none'}"
        )
    summary["wall_seconds"] = round(time.perf_counter() - started, 1)
    summary["rows"] = [
        {k: v for k, v in r.items() if k != "meta"} | {"peaks": r["meta"]["safety"]["peaks"]} for r in rows
    ]
    save("safety_peaks", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--benchmarks", nargs="+", default=list(JOBS), choices=list(JOBS))
    args = parser.parse_args()
    anyio.run(main, args.benchmarks)
