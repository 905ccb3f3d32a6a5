"""The skill tier (`faea serve --tools skills`) on every benchmark, measured three ways, on seeds nothing was tuned on.

`goal`: the task-agnostic goal client (`faea.skills.goal_client`: reset's structured goal to skill calls
by the skill table, no task names) over each benchmark's tasks. Per benchmark: the tasks whose goal the
vocabulary states, solved/runs among them, skill calls per goal predicate in the tries solved at the
first try (max and mean), tool calls per solved task. Each run is a real MCP session on the in-process
server. (`--tier primitives`: the scripted agent over the five primitives on the same seeds.)

`cli`: the real Claude Code CLI, offline, against faea's generic offline model (`GoalModel`,
`faea.launcher.offline.messages`: it knows no task, it reads reset's goal) solving the same tasks with the
skill tools and with the five primitives (the library's own plan as one step call per move). Requests
and model input (request characters, and tokens estimated as characters / 4) per solved task, skills
over primitives.

`schemas`: what each request carries for the tools: the characters of each tool's name, description and
input schema (what a host sends the model), per tier.

    python bench/skill_tier.py goal --benchmarks metaworld maniskill --seeds 12 13
    python bench/skill_tier.py cli --benchmark robosuite --tasks Lift Stack Door --seed 12
    python bench/skill_tier.py schemas
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import save

LIBERO_SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10")
SEEDS = (12, 13)  # seeds and init states no session tuned or looked at (LIBERO: tuned on 0, reported on 1-3, 4-8 seen)
MANISKILL = (
    "PickCube-v1", "PushCube-v1", "PullCube-v1", "LiftPegUpright-v1", "StackCube-v1", "PokeCube-v1",
    "RollBall-v1", "PlaceSphere-v1", "StackPyramid-v1", "PegInsertionSide-v1", "PlugCharger-v1", "PullCubeTool-v1",
)  # fmt: skip


def tasks_of(benchmark: str) -> list[str]:
    """The benchmark's tasks the goal client is measured on (LIBERO: the four core suites; ManiSkill: those
    that need no download)."""
    from faea.adapters.registry import get_benchmark

    if benchmark == "maniskill":
        return list(MANISKILL)
    catalogue = [t.id for t in get_benchmark(benchmark).tasks() if not t.needs]
    if benchmark == "libero":
        return [t for t in catalogue if t.split("/")[0] in LIBERO_SUITES]
    return catalogue


async def goal_run(benchmark: str, task: str, seed: int, tier: str = "skills") -> dict[str, Any]:
    from mcp.client import Client

    from faea.server.mcp.server import build_server
    from faea.server.session.session import ServerConfig
    from faea.skills import NoSkillError
    from faea.skills.agent import found_in, solve
    from faea.skills.goal_client import GoalRun, solve_goal
    from faea.skills.mcp_tools import McpTools

    started = time.perf_counter()
    stated = True
    with tempfile.TemporaryDirectory() as out:
        config = ServerConfig(benchmark=benchmark, task=task, seed=seed, out_root=Path(out), tools=tier)
        async with Client(build_server(config)) as client:
            tools = McpTools(client)
            try:
                if tier == "skills":
                    run = await solve_goal(tools)
                else:  # the same library's plan over the five primitives: the scripted agent
                    report = await solve(client, benchmark, task, video=False)
                    run = GoalRun(report["success"], report["tries"], failures=report["failed_tries"])
                    tools.calls = report["tool_calls"]
            except Exception as exc:  # an unstated goal is a result; anything else is a bug to see
                if found_in(exc, NoSkillError) is None:
                    raise
                run, stated = GoalRun(failures=[str(found_in(exc, NoSkillError))]), False
    per_predicate = run.calls_per_predicate(run.tries)
    return {
        "benchmark": benchmark,
        "task": task,
        "seed": seed,
        "stated": stated,
        "success": run.success,
        "tries": run.tries,
        "tool_calls": tools.calls,
        "max_calls_per_predicate": max(per_predicate.values(), default=0),
        "mean_calls_per_predicate": round(statistics.fmean(per_predicate.values()), 2) if per_predicate else 0,
        "failures": run.failures[-1:],
        "seconds": round(time.perf_counter() - started, 1),
    }


def summarize_goal(rows: list[dict[str, Any]]) -> dict[str, Any]:
    stated = [r for r in rows if r["stated"]]
    solved = [r for r in stated if r["success"]]
    first_try = [r for r in solved if r["tries"] == 1]
    return {
        "tasks": len({r["task"] for r in rows}),
        "stated_tasks": len({r["task"] for r in stated}),
        "runs": len(stated),
        "solved": len(solved),
        "share": round(len(solved) / len(stated), 3) if stated else None,
        "max_calls_per_predicate": max((r["max_calls_per_predicate"] for r in first_try), default=None),
        "mean_calls_per_predicate": round(statistics.fmean(r["mean_calls_per_predicate"] for r in first_try), 2)
        if first_try
        else None,
        "tool_calls_per_solved": statistics.median(r["tool_calls"] for r in solved) if solved else None,
        "failures": [f"{r['task']} seed {r['seed']}: {r['failures']}" for r in stated if not r["success"]],
    }


async def bench_goal(benchmarks: list[str], seeds: tuple[int, ...], tier: str) -> dict[str, Any]:
    summary: dict[str, Any] = {"seeds": list(seeds), "tier": tier, "benchmarks": {}}
    for benchmark in benchmarks:
        rows = []
        for task in tasks_of(benchmark):
            for seed in seeds:
                row = await goal_run(benchmark, task, seed, tier)
                rows.append(row)
                print(f"  {benchmark} {task} seed {seed}: {'solved' if row['success'] else 'FAILED'} in "
                      f"{row['tries']} tries, {row['max_calls_per_predicate']} calls/predicate max "
                      f"{'' if row['stated'] else '(unstated)'} {row['failures']}", flush=True)  # fmt: skip
        s = summary["benchmarks"][benchmark] = {**summarize_goal(rows), "rows": rows}
        print(f"{benchmark}: {s['solved']}/{s['runs']} solved ({s['share']}) over {s['stated_tasks']} stated "
              f"of {s['tasks']} tasks; skill calls per predicate (first-try solves): max {s['max_calls_per_predicate']}, "
              f"mean {s['mean_calls_per_predicate']}; tool calls per solved task {s['tool_calls_per_solved']}",
              flush=True)  # fmt: skip
        save(f"skill_tier_goal_{tier}", summary)
    return summary


async def cli_run(benchmark: str, tier: str, task: str, seed: int) -> dict[str, Any]:
    from faea.agent_config import AgentSettings
    from faea.launcher.offline.messages import FakeMessagesAPI, GoalModel, RecordingProxy, offline_env
    from faea.launcher.run import RunRequest, run_task

    model = GoalModel(tier)
    with tempfile.TemporaryDirectory() as scratch, FakeMessagesAPI(model) as api, RecordingProxy() as proxy:
        env = offline_env(Path(scratch) / "home", api, proxy)
        settings = AgentSettings(model="goal-fake", env=env, tools=tier)
        request = RunRequest(benchmark, task, seed, agent="claude", settings=settings)
        meta = await run_task(request, Path(scratch) / "task", on_notice=lambda _: None)
    return {
        "benchmark": benchmark,
        "tier": tier,
        "task": task,
        "seed": seed,
        "solved": bool(meta["success"]),
        "requests": len(model.requests),
        "tool_calls": meta["tool_calls"],
        "input_chars": model.request_chars,
        "input_tokens_est": round(model.request_chars / 4),
        "largest_tool_result_chars": model.largest_result,
        "escapes": proxy.attempts,
    }


async def bench_cli(benchmark: str, tasks: list[str], seed: int) -> dict[str, Any]:
    rows = []
    for task in tasks:
        for tier in ("primitives", "skills"):
            rows.append(await cli_run(benchmark, tier, task, seed))
            r = rows[-1]
            print(f"  {tier:10s} {task} seed {seed}: solved={r['solved']} requests={r['requests']} "
                  f"input ~{r['input_tokens_est']} tokens", flush=True)  # fmt: skip
    both = [t for t in tasks if all(r["solved"] for r in rows if r["task"] == t)]

    def per_solved(tier: str, key: str) -> float:
        return statistics.fmean(r[key] for r in rows if r["tier"] == tier and r["task"] in both)

    summary: dict[str, Any] = {"benchmark": benchmark, "seed": seed, "rows": rows, "solved_by_both": both}
    if both:
        for key in ("requests", "input_tokens_est"):
            summary[f"{key}_per_solved"] = {tier: round(per_solved(tier, key), 1) for tier in ("primitives", "skills")}
            summary[f"{key}_ratio_skills_over_primitives"] = round(
                per_solved("skills", key) / per_solved("primitives", key), 3
            )
        print(f"{benchmark}, per task solved by both tiers ({len(both)}): requests {summary['requests_per_solved']}, "
              f"ratio {summary['requests_ratio_skills_over_primitives']}; input tokens "
              f"{summary['input_tokens_est_per_solved']}, ratio {summary['input_tokens_est_ratio_skills_over_primitives']}",
              flush=True)  # fmt: skip
    save(f"skill_tier_cli_{benchmark}", summary)
    return summary


async def bench_schemas() -> dict[str, Any]:
    """Characters of each tool's name, description and input schema (what a host sends the model each request)."""
    from mcp.client import Client

    from faea.server.mcp.server import build_server
    from faea.server.session.session import ServerConfig

    summary: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as out:
        for tier in ("primitives", "skills"):
            config = ServerConfig(benchmark="fake", task="pick-place", out_root=Path(out), tools=tier)
            async with Client(build_server(config)) as client:
                tools = (await client.list_tools()).tools
            sizes = {
                t.name: len(json.dumps({"name": t.name, "description": t.description, "input_schema": t.input_schema}))
                for t in tools
            }
            summary[tier] = {"tools": sizes, "total_chars": sum(sizes.values()), "tokens_est": sum(sizes.values()) // 4}
            print(f"{tier}: {len(sizes)} tools, {summary[tier]['total_chars']} characters "
                  f"(~{summary[tier]['tokens_est']} tokens) a request: {sizes}", flush=True)  # fmt: skip
    skills = {k: v for k, v in summary["skills"]["tools"].items() if k not in summary["primitives"]["tools"]}
    summary["skill_tools_chars"] = sum(skills.values())
    print(f"the {len(skills)} skill tools: {summary['skill_tools_chars']} characters "
          f"(~{summary['skill_tools_chars'] // 4} tokens), {summary['skill_tools_chars'] // len(skills)} a tool")  # fmt: skip
    save("skill_tier_schemas", summary)
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="part", required=True)
    goal = sub.add_parser("goal", help="the goal client over each benchmark's tasks at untuned seeds")
    goal.add_argument(
        "--benchmarks", nargs="+", default=["metaworld", "maniskill", "robosuite", "libero"],
        choices=["libero", "metaworld", "maniskill", "robosuite"],
    )  # fmt: skip
    goal.add_argument("--seeds", nargs="+", type=int, default=list(SEEDS))
    goal.add_argument(
        "--tier", choices=["skills", "primitives"], default="skills",
        help="primitives: the scripted agent (the same library's plan over the five tools), for comparison",
    )  # fmt: skip
    cli = sub.add_parser("cli", help="the real CLI offline: skills against primitives")
    cli.add_argument("--benchmark", default="libero", choices=["libero", "metaworld", "maniskill", "robosuite"])
    cli.add_argument("--tasks", nargs="+", default=[f"libero_goal/{i}" for i in range(10)])
    cli.add_argument("--seed", type=int, default=SEEDS[0])
    sub.add_parser("schemas", help="what each request carries for the tools, per tier")
    args = parser.parse_args()
    if args.part == "goal":
        anyio.run(bench_goal, args.benchmarks, tuple(args.seeds), args.tier)
    elif args.part == "cli":
        anyio.run(bench_cli, args.benchmark, args.tasks, args.seed)
    else:
        anyio.run(bench_schemas)


if __name__ == "__main__":
    main()
