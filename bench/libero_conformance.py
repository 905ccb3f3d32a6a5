"""The conformance check over every LIBERO task the package ships resources for (and robosuite's).

Too slow for CI on 2 cores (about 4 s a LIBERO task), so run by hand: prints a line per failing
task and a summary; results land in bench/results/libero_conformance.json.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.adapters.conformance import check_benchmark
from faea.adapters.registry import get_benchmark


def main(benchmarks: list[str]) -> dict:
    summary: dict = {}
    for name in benchmarks:
        started = time.perf_counter()
        failures: dict[str, list[str]] = {}
        tasks = [t.id for t in get_benchmark(name).tasks()]
        for task in tasks:
            try:
                problems = check_benchmark(name, [task])[task]
            except Exception as exc:  # a task that cannot even be built is a failure too
                problems = [f"{type(exc).__name__}: {exc}"]
            if problems:
                failures[task] = problems
                print(f"FAIL {name} {task}: {problems}", flush=True)
        summary[name] = {
            "tasks": len(tasks),
            "passed": len(tasks) - len(failures),
            "failures": failures,
            "wall_seconds": round(time.perf_counter() - started, 1),
        }
        print(f"{name}: {summary[name]['passed']}/{len(tasks)} conform ({summary[name]['wall_seconds']} s)", flush=True)
    save("libero_conformance", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("benchmarks", nargs="*", default=["robosuite", "libero"])
    main(parser.parse_args().benchmarks)
