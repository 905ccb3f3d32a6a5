"""ManiSkill3 adapter speed on this machine: import + first reset, warm reset, steps/s, render.

Run as a fresh process (the import time is part of the measurement). Goal: >= 100 steps/s
state-only. Prints one line per measure and writes bench/results/maniskill_speed.json.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.adapters.base import Action
from faea.adapters.registry import get_benchmark


def offline_tasks() -> list[str]:
    """The paper's tasks whose assets are installed here (the 11 that need no download, by default)."""
    from faea.adapters.maniskill import missing_asset_packs

    paper = [t.id for t in get_benchmark("maniskill").tasks() if t.suite == "paper"]
    return [task for task in paper if not missing_asset_packs(task)]


def steps_per_second(adapter, steps: int) -> dict[str, float]:
    """Control steps toward targets that keep moving (the arm never settles), with and without state()."""
    adapter.reset(0)
    start = adapter.hand_position()
    rng = np.random.default_rng(0)
    targets = [start + rng.uniform(-0.08, 0.08, 3) for _ in range(steps // 10 + 1)]
    t0 = time.perf_counter()
    for i in range(steps):
        adapter.apply(Action(tuple(targets[i // 10]), 1.0 if (i // 25) % 2 else -1.0))
    bare = steps / (time.perf_counter() - t0)
    adapter.reset(0)
    t0 = time.perf_counter()
    for i in range(steps):
        adapter.apply(Action(tuple(targets[i // 10]), 1.0 if (i // 25) % 2 else -1.0))
        adapter.state()
    with_state = steps / (time.perf_counter() - t0)
    return {"apply": round(bare, 1), "apply_and_state": round(with_state, 1)}


def main(task: str, steps: int, frames: int, size: int) -> dict:
    t0 = time.perf_counter()
    benchmark = get_benchmark("maniskill")
    adapter = benchmark.make(task)  # imports mani_skill, builds the env, resets with seed 0
    first = time.perf_counter() - t0
    resets = []
    for seed in range(1, 21):
        t = time.perf_counter()
        adapter.reset(seed)
        resets.append(time.perf_counter() - t)
    render = {}
    for camera in adapter.cameras[:2]:
        samples = []
        for _ in range(frames + 1):
            adapter.apply(Action(tuple(adapter.hand_position()), -1.0))
            t = time.perf_counter()
            adapter.render(camera, size, size)
            samples.append(time.perf_counter() - t)
        render[camera] = {
            "first_ms": round(samples[0] * 1000),
            "ms_per_frame": round(statistics.median(samples[1:]) * 1000, 1),
        }
    rates = {task: steps_per_second(adapter, steps)}
    adapter.close()
    for other in offline_tasks():
        if other != task:
            extra = benchmark.make(other)
            rates[other] = steps_per_second(extra, steps)
            extra.close()
    summary = {
        "task": task,
        "import_and_first_reset_s": round(first, 2),
        "warm_reset_ms_median": round(statistics.median(resets) * 1000, 2),
        "steps_per_s": rates,
        "render": {"size": [size, size], **render},
    }
    pick = rates[task]
    print(
        f"{task}: import + make + first reset {summary['import_and_first_reset_s']} s; warm reset {summary['warm_reset_ms_median']} ms (median of 20)"
    )
    print(f"{task}: {pick['apply']} steps/s state-only ({pick['apply_and_state']} with state() every step)")
    for camera, numbers in render.items():
        print(
            f"{task}: render {camera} {size}x{size}: {numbers['ms_per_frame']} ms/frame (first frame {numbers['first_ms']} ms)"
        )
    for other, rate in rates.items():
        print(f"  {other:<22} {rate['apply']:>7} steps/s   {rate['apply_and_state']:>7} with state()")
    print(f"slowest task: {min(r['apply'] for r in rates.values())} steps/s (goal >= 100)")
    save("maniskill_speed", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="PickCube-v1")
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--size", type=int, default=224)
    args = parser.parse_args()
    main(args.task, args.steps, args.frames, args.size)
