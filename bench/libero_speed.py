"""Per-session speed of the LIBERO and robosuite adapters: warm reset, control steps/s, peak memory.

Each task runs in a fresh process, as a session's worker does: build the adapter, time 20 warm
resets (cycling init states), 300 control steps with no rendering, one 224x224 image, and read
the process's peak RSS. Goals (issue #3): reset <= 50 ms, >= 60 steps/s, <= 2 GB per session.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import save

TASKS = [
    ("libero", "libero_object/0"),
    ("libero", "libero_spatial/0"),
    ("libero", "libero_goal/0"),
    ("libero", "libero_90/0"),
    ("libero", "libero_10/0"),
    ("robosuite", "Lift"),
    ("robosuite", "Stack"),
]


def measure(benchmark: str, task: str) -> dict:
    import numpy as np

    from faea.adapters.base import Action
    from faea.adapters.registry import get_benchmark

    started = time.perf_counter()
    adapter = get_benchmark(benchmark).make(task)
    make_s = time.perf_counter() - started
    resets = []
    for i in range(20):
        t0 = time.perf_counter()
        adapter.reset(i % 10)
        resets.append(time.perf_counter() - t0)
    adapter.reset(0)
    home = adapter.hand_position()
    t0 = time.perf_counter()
    for i in range(300):  # sweep a 10 cm circle so the controller always works
        angle = 2 * np.pi * i / 100
        target = home + 0.1 * np.array([np.cos(angle) - 1, np.sin(angle), 0.0])
        adapter.apply(Action(tuple(float(v) for v in target), -1.0 if i % 100 < 50 else 1.0))
    steps_per_s = 300 / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    adapter.render(adapter.cameras[0], 224, 224)
    first_image_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(5):
        adapter.render(adapter.cameras[0], 224, 224)
    image_ms = (time.perf_counter() - t0) / 5 * 1000
    adapter.close()
    return {
        "benchmark": benchmark,
        "task": task,
        "make_s": round(make_s, 2),
        "warm_reset_ms_median": round(statistics.median(resets) * 1000, 1),
        "warm_reset_ms_max": round(max(resets) * 1000, 1),
        "steps_per_s": round(steps_per_s, 1),
        "first_image_s": round(first_image_s, 2),
        "image_224_ms": round(image_ms, 1),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
    }


def main() -> dict:
    rows = []
    for benchmark, task in TASKS:
        done = subprocess.run(
            [sys.executable, __file__, "--one", benchmark, task], capture_output=True, text=True, check=True
        )
        row = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(
            f"{benchmark:<10} {task:<18} make {row['make_s']:>5} s  reset {row['warm_reset_ms_median']:>5} ms "
            f"(max {row['warm_reset_ms_max']})  {row['steps_per_s']:>6} steps/s  image {row['image_224_ms']} ms  "
            f"peak RSS {row['peak_rss_mb']} MB",
            flush=True,
        )
    summary = {
        "rows": rows,
        "worst_warm_reset_ms_median": max(r["warm_reset_ms_median"] for r in rows),
        "slowest_steps_per_s": min(r["steps_per_s"] for r in rows),
        "largest_peak_rss_mb": max(r["peak_rss_mb"] for r in rows),
    }
    print(
        f"\nworst median warm reset {summary['worst_warm_reset_ms_median']} ms (goal <= 50); slowest "
        f"{summary['slowest_steps_per_s']} steps/s (goal >= 60); largest peak RSS {summary['largest_peak_rss_mb']} MB "
        "(goal <= 2048)"
    )
    save("libero_speed", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--one", nargs=2, metavar=("BENCHMARK", "TASK"), help="measure one task in this process")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure(*args.one)))
    else:
        main()
