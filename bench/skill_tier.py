"""The skill tier (`faea serve --tools skills`), measured two ways, on init states nothing was tuned on.

`goal`: the task-agnostic goal client (`faea.skills.goal_client`: reset's structured goal to skill
calls, no task names) over LIBERO suites at init states 4 and 5 (the scripted agent was tuned on 0 and
reported on 1-3). Per suite: solved/total, skill calls per goal predicate in the solved try (max and
mean), tool calls per solved task. Each run is a real MCP session on the in-process server.

`cli`: the real Claude Code CLI, offline, against the tests' generic fake model (it knows no task: it
reads reset's goal) solving the same LIBERO goal tasks with the skill tools and with the five
primitives (the library's own plan as one step call per move). Requests and model input (request
characters, and tokens estimated as characters / 4) per solved task, skills over primitives.

    python bench/skill_tier.py goal --suites libero_goal libero_spatial
    python bench/skill_tier.py cli --tasks libero_goal/0 libero_goal/3 --seed 4
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import anyio

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' fake Messages API and model
from common import save

SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10")
INIT_STATES = (4, 5)


async def goal_run(task: str, seed: int, tier: str = "skills") -> dict[str, Any]:
    from mcp.client import Client

    from faea.server.mcp.server import build_server
    from faea.server.session.session import ServerConfig
    from faea.skills.agent import solve
    from faea.skills.goal_client import GoalRun, solve_goal
    from faea.skills.mcp_tools import McpTools

    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        config = ServerConfig(benchmark="libero", task=task, seed=seed, out_root=Path(out), tools=tier)
        async with Client(build_server(config)) as client:
            tools = McpTools(client)
            if tier == "skills":
                run = await solve_goal(tools)
            else:  # the same library's plan over the five primitives: the scripted agent
                report = await solve(client, "libero", task, video=False)
                run = GoalRun(report["success"], report["tries"], failures=report["failed_tries"])
                tools.calls = report["tool_calls"]
    per_predicate = run.calls_per_predicate(run.tries)
    return {
        "task": task,
        "seed": seed,
        "success": run.success,
        "tries": run.tries,
        "tool_calls": tools.calls,
        "max_calls_per_predicate": max(per_predicate.values(), default=0),
        "mean_calls_per_predicate": round(statistics.fmean(per_predicate.values()), 2) if per_predicate else 0,
        "failures": run.failures,
        "seconds": round(time.perf_counter() - started, 1),
    }


async def bench_goal(suites: list[str], seeds: tuple[int, ...], tier: str) -> dict[str, Any]:
    from faea.adapters.registry import get_benchmark

    catalogue = get_benchmark("libero").tasks()
    summary: dict[str, Any] = {"init_states": list(seeds), "tier": tier, "suites": {}}
    for suite in suites:
        rows = []
        for task in [t.id for t in catalogue if t.id.startswith(f"{suite}/") and not t.needs]:
            for seed in seeds:
                rows.append(await goal_run(task, seed, tier))
                row = rows[-1]
                print(f"  {task} init {seed}: {'solved' if row['success'] else 'FAILED'} in {row['tries']} tries, "
                      f"{row['max_calls_per_predicate']} calls/predicate max {row['failures'][-1:]}", flush=True)  # fmt: skip
        solved = [r for r in rows if r["success"]]
        first_try = [r for r in solved if r["tries"] == 1]
        summary["suites"][suite] = {
            "solved": len(solved),
            "runs": len(rows),
            "max_calls_per_predicate": max((r["max_calls_per_predicate"] for r in first_try), default=None),
            "mean_calls_per_predicate": round(statistics.fmean(r["mean_calls_per_predicate"] for r in first_try), 2)
            if first_try
            else None,
            "tool_calls_per_solved": statistics.median(r["tool_calls"] for r in solved) if solved else None,
            "rows": rows,
        }
        s = summary["suites"][suite]
        print(f"{suite}: {s['solved']}/{s['runs']} solved; skill calls per predicate (solved at the first try): "
              f"max {s['max_calls_per_predicate']}, mean {s['mean_calls_per_predicate']}; "
              f"tool calls per solved task {s['tool_calls_per_solved']}", flush=True)  # fmt: skip
    save("skill_tier_goal" if tier == "skills" else "skill_tier_goal_primitives", summary)
    return summary


async def cli_run(tier: str, task: str, seed: int) -> dict[str, Any]:
    from faea.agent_config import AgentSettings
    from faea.launcher.run import RunRequest, run_task
    from tests.launcher.fake_anthropic import FakeMessagesAPI, RecordingProxy, offline_env
    from tests.launcher.goal_model import GoalModel

    model = GoalModel(tier)
    with tempfile.TemporaryDirectory() as scratch, FakeMessagesAPI(model) as api, RecordingProxy() as proxy:
        env = offline_env(Path(scratch) / "home", api, proxy)
        settings = AgentSettings(model="goal-fake", env=env, tools=tier)
        request = RunRequest("libero", task, seed, agent="claude", settings=settings)
        meta = await run_task(request, Path(scratch) / "task", on_notice=lambda _: None)
    return {
        "tier": tier,
        "task": task,
        "seed": seed,
        "solved": bool(meta["success"]),
        "requests": len(model.requests),
        "tool_calls": meta["tool_calls"],
        "input_chars": model.request_chars,
        "input_tokens_est": round(model.request_chars / 4),
        "escapes": proxy.attempts,
    }


async def bench_cli(tasks: list[str], seed: int) -> dict[str, Any]:
    rows = []
    for task in tasks:
        for tier in ("primitives", "skills"):
            rows.append(await cli_run(tier, task, seed))
            r = rows[-1]
            print(f"  {tier:10s} {task} init {seed}: solved={r['solved']} requests={r['requests']} "
                  f"input ~{r['input_tokens_est']} tokens", flush=True)  # fmt: skip
    both = [t for t in tasks if all(r["solved"] for r in rows if r["task"] == t)]

    def per_solved(tier: str, key: str) -> float:
        return statistics.fmean(r[key] for r in rows if r["tier"] == tier and r["task"] in both)

    summary: dict[str, Any] = {"seed": seed, "rows": rows, "solved_by_both": both}
    if both:
        for key in ("requests", "input_tokens_est"):
            summary[f"{key}_per_solved"] = {tier: round(per_solved(tier, key), 1) for tier in ("primitives", "skills")}
            summary[f"{key}_ratio_skills_over_primitives"] = round(
                per_solved("skills", key) / per_solved("primitives", key), 3
            )
        print(f"per task solved by both tiers ({len(both)}): requests {summary['requests_per_solved']}, ratio "
              f"{summary['requests_ratio_skills_over_primitives']}; input tokens {summary['input_tokens_est_per_solved']}, "
              f"ratio {summary['input_tokens_est_ratio_skills_over_primitives']}", flush=True)  # fmt: skip
    save("skill_tier_cli", summary)
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="part", required=True)
    goal = sub.add_parser("goal", help="the goal client over LIBERO suites at untuned init states")
    goal.add_argument("--suites", nargs="+", default=list(SUITES), choices=SUITES)
    goal.add_argument("--init-states", nargs="+", type=int, default=list(INIT_STATES))
    goal.add_argument(
        "--tier", choices=["skills", "primitives"], default="skills",
        help="primitives: the scripted agent (the same library's plan over the five tools), for comparison",
    )  # fmt: skip
    cli = sub.add_parser("cli", help="the real CLI offline: skills against primitives")
    cli.add_argument("--tasks", nargs="+", default=[f"libero_goal/{i}" for i in range(10)])
    cli.add_argument("--seed", type=int, default=4)
    args = parser.parse_args()
    if args.part == "goal":
        anyio.run(bench_goal, args.suites, tuple(args.init_states), args.tier)
    else:
        anyio.run(bench_cli, args.tasks, args.seed)


if __name__ == "__main__":
    main()
