"""The scripted agent over the paper's task set, on the seeds and init states it was not tuned on.

Tuned on: LIBERO init state 0, MetaWorld seed 0, ManiSkill seeds 0-4. Reported here: LIBERO init
states 1-3 (libero_90 and the LIBERO-PRO suites: init state 1, the time it takes), MetaWorld
seeds 1-4, ManiSkill seeds 5-9, robosuite seed 1. Every run is a real MCP session on `faea serve`
over stdio; a success counts only when the server verified it (`check_success`).

Prints, per suite: solved/total against the issue's goal, tool calls and control steps per solved
task (median), tries to success (mean), and each failure with its class. Rows are appended to
bench/results/oracle_coverage.jsonl as they finish (`--resume` skips those already there); the
summary goes to bench/results/oracle_coverage.json.

    python bench/oracle_coverage.py                       # every suite (hours on 2 cores)
    python bench/oracle_coverage.py --suites libero_goal metaworld --jobs 2
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import RESULTS, save


@dataclass(frozen=True)
class Suite:
    benchmark: str
    tasks: Callable[[], list[str]]
    seeds: tuple[int, ...]
    goal: float  # the share of runs the issue asks for
    paper: str = ""


def _catalogue(benchmark: str, prefix: str = "") -> Callable[[], list[str]]:
    def tasks() -> list[str]:
        from faea.adapters.registry import get_benchmark

        return [t.id for t in get_benchmark(benchmark).tasks() if t.id.startswith(prefix) and not t.needs]

    return tasks


def _listed(*names: str) -> Callable[[], list[str]]:
    return lambda: list(names)


MANISKILL_OFFLINE = (
    "PickCube-v1", "PushCube-v1", "PullCube-v1", "LiftPegUpright-v1", "StackCube-v1", "PokeCube-v1",
    "RollBall-v1", "PlaceSphere-v1", "StackPyramid-v1", "PegInsertionSide-v1", "PlugCharger-v1",
)  # fmt: skip
LIBERO_PRO = (
    "libero_spatial_object", "libero_object_object", "libero_goal_object", "libero_10_object",
    "libero_spatial_swap", "libero_object_swap", "libero_goal_swap", "libero_10_swap",
    "libero_spatial_lan", "libero_object_lan", "libero_goal_lan", "libero_10_lan",
    "libero_spatial_task", "libero_object_task", "libero_goal_task", "libero_10_task",
)  # fmt: skip

SUITES: dict[str, Suite] = {
    "libero_spatial": Suite("libero", _catalogue("libero", "libero_spatial/"), (1, 2, 3), 0.9, "90 %"),
    "libero_object": Suite("libero", _catalogue("libero", "libero_object/"), (1, 2, 3), 1.0, "100 %"),
    "libero_goal": Suite("libero", _catalogue("libero", "libero_goal/"), (1, 2, 3), 0.8, "80 %"),
    "libero_10": Suite("libero", _catalogue("libero", "libero_10/"), (1, 2, 3), 0.7),
    "libero_90": Suite("libero", _catalogue("libero", "libero_90/"), (1,), 75 / 90, "83.3 %"),
    **{name: Suite("libero", _catalogue("libero", f"{name}/"), (1,), 0.8) for name in LIBERO_PRO},
    "metaworld": Suite("metaworld", _catalogue("metaworld"), (1, 2, 3, 4), 48 / 50, "96 %"),
    "maniskill": Suite("maniskill", _listed(*MANISKILL_OFFLINE), (5, 6, 7, 8, 9), 47 / 55, "85.7 % over 70"),
    "robosuite": Suite("robosuite", _catalogue("robosuite"), (1,), 10 / 12),
}

# Failure classes, from the scripted agent's stop reason (its strategy says why it gave up).
FAILURE_CLASSES = [
    ("no skill", r"no scripted skill|no strategy|NoSkill"),
    ("grasp missed", r"could not grasp|did not rise"),
    ("joint short of its range", r"did not (reach|turn into) its"),
    ("hand blocked", r"could not get behind|stalled"),
    ("episode limit", r"episode limit"),
    ("placed off target", r"ran to its end"),
    ("tool error", r"^error"),
]


def failure_class(reason: str) -> str:
    for name, pattern in FAILURE_CLASSES:
        if re.search(pattern, reason):
            return name
    return "other"


async def run_one(benchmark: str, task: str, seed: int) -> dict[str, Any]:
    from faea.launcher.scripted import solve_over_stdio
    from faea.skills import NoSkillError
    from faea.skills.agent import found_in

    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        try:
            report = await solve_over_stdio(benchmark, task, seed=seed, out=Path(out), video=False)
        except Exception as exc:  # a goal without a skill is a result; anything else is a bug to see
            missing = found_in(exc, NoSkillError)
            if missing is None:
                raise
            report = {
                "success": False,
                "tries": 0,
                "tool_calls": 0,
                "steps": None,
                "stop_reason": f"no skill: {missing}",
            }
    row = {
        "benchmark": benchmark,
        "task": task,
        "seed": seed,
        "success": bool(report["success"]),
        "tries": report["tries"],
        "tool_calls": report["tool_calls"],
        "steps": report["steps"],
        "stop_reason": report["stop_reason"],
        "seconds": round(time.perf_counter() - started, 1),
    }
    if not row["success"]:
        row["failure_class"] = failure_class(row["stop_reason"])
    return row


def summarize(name: str, suite: Suite, rows: list[dict[str, Any]]) -> dict[str, Any]:
    solved = [r for r in rows if r["success"]]

    def median(key: str) -> float | None:
        values = [r[key] for r in solved if r[key] is not None]
        return round(statistics.median(values), 1) if values else None

    classes: dict[str, int] = {}
    for r in rows:
        if not r["success"]:
            classes[r["failure_class"]] = classes.get(r["failure_class"], 0) + 1
    return {
        "suite": name,
        "benchmark": suite.benchmark,
        "seeds": list(suite.seeds),
        "solved": len(solved),
        "total": len(rows),
        "goal": f">= {suite.goal:.0%}" if suite.goal < 1 else "all",
        "meets_goal": len(rows) > 0 and len(solved) >= suite.goal * len(rows) - 1e-9,
        "paper": suite.paper,
        "tool_calls_per_solved": median("tool_calls"),
        "control_steps_per_solved": median("steps"),
        "tries_to_success": round(statistics.mean(r["tries"] for r in solved), 2) if solved else None,
        "failure_classes": classes,
        "failures": [
            f"{r['task']} seed {r['seed']}: {r['failure_class']} ({r['stop_reason'][:120]})"
            for r in rows
            if not r["success"]
        ],
    }


def load_rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


async def main(names: list[str], jobs: int, resume: bool, seeds: list[int] | None) -> dict[str, Any]:
    RESULTS.mkdir(exist_ok=True)
    log = RESULTS / "oracle_coverage.jsonl"
    done = {(r["benchmark"], r["task"], r["seed"]): r for r in load_rows(log)} if resume else {}
    if not resume:
        log.write_text("")
    plan = [
        (name, SUITES[name].benchmark, task, seed)
        for name in names
        for task in SUITES[name].tasks()
        for seed in (seeds or SUITES[name].seeds)
    ]
    todo = [job for job in plan if job[1:] not in done]
    print(
        f"{len(plan)} runs in {len(names)} suites; {len(plan) - len(todo)} already done; {jobs} at a time", flush=True
    )
    limiter = anyio.CapacityLimiter(jobs)
    started = time.perf_counter()

    async def play(name: str, benchmark: str, task: str, seed: int) -> None:
        async with limiter:
            row = await run_one(benchmark, task, seed)
        done[(benchmark, task, seed)] = row
        with log.open("a") as stream:
            stream.write(json.dumps(row) + "\n")
        mark = "ok  " if row["success"] else "FAIL"
        why = "" if row["success"] else f" {row['failure_class']}: {row['stop_reason'][:100]}"
        print(f"{mark} {name:<22} {task:<28} seed={seed} tries={row['tries']} calls={row['tool_calls']} "
              f"steps={row['steps']} {row['seconds']} s{why}", flush=True)  # fmt: skip

    async with anyio.create_task_group() as group:
        for job in todo:
            group.start_soon(play, *job)
    suites = []
    for name in names:
        keys = [(SUITES[name].benchmark, task, seed) for n, _, task, seed in plan if n == name]
        suites.append(summarize(name, SUITES[name], [done[key] for key in keys if key in done]))
    print("\n| suite | seeds | solved | goal | paper | tool calls / solved | steps / solved | tries | failures |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s in suites:
        classes = ", ".join(f"{k} {v}" for k, v in sorted(s["failure_classes"].items(), key=lambda kv: -kv[1]))
        print(f"| {s['suite']} | {','.join(map(str, s['seeds']))} | {s['solved']}/{s['total']} | {s['goal']} | "
              f"{s['paper']} | {s['tool_calls_per_solved']} | {s['control_steps_per_solved']} | "
              f"{s['tries_to_success']} | {classes or '-'} |")  # fmt: skip
    summary = {"suites": suites, "wall_seconds": round(time.perf_counter() - started, 1), "jobs": jobs}
    previous = (
        json.loads((RESULTS / "oracle_coverage.json").read_text())
        if (RESULTS / "oracle_coverage.json").exists()
        else {}
    )
    merged = {s["suite"]: s for s in previous.get("suites", [])} | {s["suite"]: s for s in suites}
    save("oracle_coverage", {**summary, "suites": list(merged.values())})
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suites", nargs="+", default=list(SUITES), choices=list(SUITES), metavar="SUITE",
                        help=f"which suites (default: all): {', '.join(SUITES)}")  # fmt: skip
    parser.add_argument("--seeds", type=int, nargs="+", help="override every suite's reporting seeds")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (each is a server and a simulator)")
    parser.add_argument("--resume", action="store_true", help="keep the rows already in oracle_coverage.jsonl")
    args = parser.parse_args()
    anyio.run(main, args.suites, args.jobs, args.resume, args.seeds)
