"""The skill-based scripted agent on ManiSkill3's 11 offline tasks and robosuite's 12 tasks, on the
reporting seeds (tuned on ManiSkill seeds 0-4 and robosuite seed 0; reported on ManiSkill 5-9 and
robosuite 1-3), each episode through its own `faea serve` over stdio with the benchmark's own
episode limits, and every success replayed from its episode.json in a fresh simulator.

Goals: ManiSkill >= 47/55; robosuite >= 10/12 tasks. Prints per suite: solved/total, tool calls and
control steps per solved episode, tries to success, the reason of each failure, a per-task table;
writes bench/results/scripted_maniskill_robosuite.json.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import save

MANISKILL = [
    "PickCube-v1", "PushCube-v1", "PullCube-v1", "LiftPegUpright-v1", "StackCube-v1", "PokeCube-v1",
    "RollBall-v1", "PlaceSphere-v1", "StackPyramid-v1", "PegInsertionSide-v1", "PlugCharger-v1",
]  # fmt: skip
ROBOSUITE = [
    "Lift", "Stack", "PickPlace", "PickPlaceMilk", "PickPlaceBread", "PickPlaceCereal", "PickPlaceCan",
    "NutAssembly", "NutAssemblySquare", "NutAssemblyRound", "Door", "Wipe",
]  # fmt: skip
SUITES = {"maniskill": (MANISKILL, [5, 6, 7, 8, 9]), "robosuite": (ROBOSUITE, [1, 2, 3])}


async def one(benchmark: str, task: str, seed: int, root: Path, replay_successes: bool) -> dict[str, Any]:
    from faea.launcher.scripted import solve_over_stdio
    from faea.server.replay import replay
    from faea.server.session.episode import load_episode

    out = root / f"{benchmark}-{task}-{seed}"
    started = time.perf_counter()
    report = await solve_over_stdio(benchmark, task, seed=seed, out=out, video=False)
    row = {**report, "seed": seed, "seconds": round(time.perf_counter() - started, 1), "replay_success": None}
    if report["success"] and replay_successes:
        (folder,) = [p for p in out.iterdir() if p.is_dir()]
        row["replay_success"] = bool((await replay(load_episode(folder / "episode.json")))["success"])
    mark = "ok  " if report["success"] else "FAIL"
    print(
        f"{mark} {benchmark}/{task:<20} seed={seed} tries={report['tries']} calls={report['tool_calls']} "
        f"steps={report['steps']} replay={row['replay_success']} {row['seconds']} s"
        + ("" if report["success"] else f"  <- {report['stop_reason']}"),
        flush=True,
    )
    return row


def summary(rows: list[dict[str, Any]], tasks: list[str]) -> dict[str, Any]:
    solved = [r for r in rows if r["success"]]

    def stat(key: str) -> dict[str, float] | None:
        values = [r[key] for r in solved if r[key] is not None]
        return {"mean": round(statistics.mean(values), 1), "median": statistics.median(values)} if values else None

    per_task = {
        task: {
            "solved": sum(r["success"] for r in rows if r["task"] == task),
            "episodes": sum(r["task"] == task for r in rows),
            "tool_calls": [r["tool_calls"] for r in rows if r["task"] == task and r["success"]],
            "steps": [r["steps"] for r in rows if r["task"] == task and r["success"]],
            "tries": [r["tries"] for r in rows if r["task"] == task and r["success"]],
        }
        for task in tasks
    }
    return {
        "solved": len(solved),
        "episodes": len(rows),
        "tasks_solved_every_seed": sum(v["solved"] == v["episodes"] for v in per_task.values()),
        "tasks": len(tasks),
        "replayed_ok": sum(bool(r["replay_success"]) for r in solved),
        "tool_calls_per_solved": stat("tool_calls"),
        "control_steps_per_solved": stat("steps"),
        "tries_to_success": dict(sorted(Counter(r["tries"] for r in solved).items())),
        "failures": [f"{r['task']} seed {r['seed']}: {r['stop_reason']}" for r in rows if not r["success"]],
        "per_task": per_task,
    }


def print_suite(name: str, seeds: list[int], s: dict[str, Any]) -> None:
    print(
        f"\n{name} (seeds {seeds}): solved {s['solved']}/{s['episodes']} episodes, "
        f"{s['tasks_solved_every_seed']}/{s['tasks']} tasks on every seed; replayed {s['replayed_ok']}/{s['solved']}; "
        f"tool calls per solved {s['tool_calls_per_solved']}; control steps per solved {s['control_steps_per_solved']}; "
        f"tries to success {s['tries_to_success']}"
    )
    print(f"  {'task':<22}{'solved':>8}{'calls':>14}{'steps':>22}{'tries':>12}")
    for task, v in s["per_task"].items():
        print(
            f"  {task:<22}{v['solved']:>5}/{v['episodes']:<2}{v['tool_calls']!s:>14}{v['steps']!s:>22}{v['tries']!s:>12}"
        )
    for failure in s["failures"]:
        print(f"  failed: {failure}")


async def main(suites: list[str], replay_successes: bool) -> dict[str, Any]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    started = time.perf_counter()
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in suites:
            tasks, seeds = SUITES[name]
            rows = [await one(name, task, seed, Path(tmp), replay_successes) for task in tasks for seed in seeds]
            results[name] = {"seeds": seeds, **summary(rows, tasks), "rows": rows}
    for name in suites:
        print_suite(name, results[name]["seeds"], results[name])
    results["wall_seconds"] = round(time.perf_counter() - started, 1)
    save("scripted_maniskill_robosuite", results)
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--suites", default="maniskill,robosuite", help="comma-separated: maniskill, robosuite")
    parser.add_argument("--no-replay", action="store_true", help="skip replaying the successes")
    args = parser.parse_args()
    anyio.run(main, args.suites.split(","), not args.no_replay)
