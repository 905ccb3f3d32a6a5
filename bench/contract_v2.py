"""Tool contract v2, measured: orientation accuracy, LIBERO settle steps, get_obs size per benchmark.

* orientation: from reset, hold the hand's position and turn it (+45° and +90° yaw, a 20° tilt);
  reports the angle error when the segment ends and the control steps it took, per adapter;
* settle: the no-op control steps each LIBERO init state needs before it is at rest, per suite;
* get_obs size: the state a model reads after reset, in characters and tokens (characters / 4,
  the estimate round 1 used), per benchmark and per LIBERO suite (goal: object scenes <= 150).

Adapters are driven directly (`faea.adapters.driver`), as the worker drives them.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.adapters import driver
from faea.adapters.registry import get_benchmark
from faea.server.mcp.results import _compact

ORIENTATION_TASKS = [
    ("fake", "pick-place"),
    ("robosuite", "Lift"),
    ("libero", "libero_object/0"),
    ("maniskill", "PickCube-v1"),
]
TURNS = {"yaw +45": (0, 0, 45), "yaw +90": (0, 0, 90), "tilt 20": (0, 20, 0)}
TOKEN_TASKS = [
    ("fake", "pick-place"),
    ("metaworld", "pick-place-v3"),
    ("metaworld", "assembly-v3"),
    ("robosuite", "Lift"),
    ("robosuite", "PickPlace"),
    ("maniskill", "PickCube-v1"),
    ("maniskill", "StackPyramid-v1"),
]
SUITES = ["libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90"]


def orientation() -> list[dict]:
    rows = []
    for benchmark, task in ORIENTATION_TASKS:
        adapter = get_benchmark(benchmark).make(task)
        try:
            for label, (droll, dpitch, dyaw) in TURNS.items():
                driver.reset_settled(adapter, 0)
                roll, pitch, yaw = adapter.state()["hand_rpy"]
                hand = tuple(float(v) for v in adapter.hand_position())
                segment = driver.Segment(
                    target=hand,  # type: ignore[arg-type]
                    gripper=-1.0,
                    max_steps=120,
                    tolerance=0.005,
                    orientation=(roll + droll, pitch + dpitch, yaw + dyaw),
                    angle_tolerance=2.0,
                )
                ran = driver.run_segment(adapter, segment)
                rows.append(
                    {
                        "benchmark": benchmark,
                        "task": task,
                        "turn": label,
                        "angle_error_deg": round(ran.angle_error or 0.0, 2),
                        "steps": ran.steps,
                        "reached": ran.reached,
                        "position_drift_mm": round(ran.distance * 1000, 1),
                    }
                )
                print(
                    f"{benchmark:10s} {task:18s} {label:8s} error {rows[-1]['angle_error_deg']:5.2f}° "
                    f"after {ran.steps:3d} steps, hand {rows[-1]['position_drift_mm']} mm off",
                    flush=True,
                )
        finally:
            adapter.close()
    return rows


def settle(per_suite: int, seeds: list[int]) -> dict:
    benchmark = get_benchmark("libero")
    summary = {}
    for suite in SUITES:
        tasks = [t.id for t in benchmark.tasks() if t.suite == suite][:per_suite]
        counts = []
        for task in tasks:
            adapter = benchmark.make(task)
            try:
                counts += [driver.reset_settled(adapter, seed) for seed in seeds]
            finally:
                adapter.close()
        summary[suite] = {
            "tasks": len(tasks),
            "resets": len(counts),
            "mean": round(statistics.mean(counts), 1),
            "max": max(counts),
        }
        print(f"settle {suite:15s} {summary[suite]}", flush=True)
    return summary


def _obs_size(adapter) -> int:
    driver.reset_settled(adapter, 0)
    return len(_compact({"t": 0, **driver.observed_state(adapter)}))


def obs_tokens(per_suite: int) -> dict:
    sizes = {}
    for benchmark, task in TOKEN_TASKS:
        adapter = get_benchmark(benchmark).make(task)
        try:
            chars = _obs_size(adapter)
        finally:
            adapter.close()
        sizes[f"{benchmark}/{task}"] = {"chars": chars, "tokens": round(chars / 4)}
        print(f"get_obs {benchmark}/{task}: {chars} chars, ~{round(chars / 4)} tokens", flush=True)
    libero = get_benchmark("libero")
    for suite in SUITES:
        tasks = [t.id for t in libero.tasks() if t.suite == suite][:per_suite]
        chars = []
        for task in tasks:
            adapter = libero.make(task)
            try:
                chars.append(_obs_size(adapter))
            finally:
                adapter.close()
        tokens = [c / 4 for c in chars]
        sizes[suite] = {
            "tasks": len(tasks),
            "tokens_mean": round(statistics.mean(tokens)),
            "tokens_max": round(max(tokens)),
        }
        print(
            f"get_obs {suite}: ~{sizes[suite]['tokens_mean']} tokens mean, {sizes[suite]['tokens_max']} max", flush=True
        )
    return sizes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--per-suite", type=int, default=10, help="LIBERO tasks per suite")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--only", choices=["orientation", "settle", "tokens"])
    args = parser.parse_args()
    result = {}
    if args.only in (None, "orientation"):
        result["orientation"] = orientation()
    if args.only in (None, "settle"):
        result["settle_steps"] = settle(args.per_suite, args.seeds)
    if args.only in (None, "tokens"):
        result["get_obs"] = obs_tokens(args.per_suite)
    save("contract_v2" if args.only is None else f"contract_v2_{args.only}", result)


if __name__ == "__main__":
    main()
