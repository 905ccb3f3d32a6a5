"""`faea run`, `batch`, `mcp-config`, `debug`: the agent side of the command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import anyio

from faea.adapters.errors import FaeaError
from faea.adapters.registry import benchmark_names, check_task
from faea.agent_config import DEFAULT_MODEL, AgentSettings, mcp_config, serve_args
from faea.cli.arguments import episode_limit, non_negative_float, non_negative_int, positive_float, positive_int
from faea.prompts import VARIANTS


def _settings(args: argparse.Namespace) -> AgentSettings:
    return AgentSettings(
        model=args.model,
        max_turns=args.max_turns,
        max_tries=args.max_tries,
        time_limit_s=args.time_limit,
        max_budget_usd=args.max_budget,
        coding_tools=args.coding_tools,
        max_episode_steps=args.max_episode_steps,
    )


def _check_out(out: str) -> Path:
    """The output root: created if missing, refused if it is a file or cannot be written."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise SystemExit(f"faea: --out {out} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SystemExit(f"faea: cannot create the output folder {out}: {exc.strerror}") from None
    return path


def cmd_run(args: argparse.Namespace) -> int:
    from faea.launcher.run import RunRequest, describe_error, fresh_folder, run_task, task_folder

    check_task(args.benchmark, args.task)
    request = RunRequest(args.benchmark, args.task, args.seed, args.prompt, _settings(args), args.agent)
    folder = fresh_folder(task_folder(_check_out(args.out), request))
    notice = lambda text: print(f"faea: {text}", file=sys.stderr)  # noqa: E731
    try:
        meta = anyio.run(lambda: run_task(request, folder, on_notice=notice))
    except KeyboardInterrupt:
        print(f"faea: interrupted; what was written is in {folder}", file=sys.stderr)
        return 130
    except Exception as exc:
        print(f"faea: the run failed: {describe_error(exc)}\nfaea: what was written is in {folder}", file=sys.stderr)
        return 1
    print(
        json.dumps(
            {
                k: meta.get(k)
                for k in ("success", "agent", "stop_reason", "num_tries", "tool_calls", "cost_usd", "wall_s")
            }
        )
    )
    if not meta["success"]:
        print(f"faea: the task was not solved ({meta.get('stop_reason')})", file=sys.stderr)
    print(f"faea: results in {folder}", file=sys.stderr)
    return 0 if meta["success"] else 1


def _engine(args: argparse.Namespace) -> Any:
    """The engine `faea batch` runs on; `--engine ray` fails here, before anything starts, without Ray."""
    from faea.launcher.batch import default_parallel
    from faea.launcher.engines import LocalEngine

    ray_only = {"--address": args.address, "--results": args.results, "--retries": args.retries}
    ray_only |= {"--memory-per-run": args.memory_per_run, "--gpus-per-run": args.gpus_per_run}
    if args.engine == "local":
        given = [flag for flag, value in ray_only.items() if value is not None]
        if given:
            raise FaeaError(f"{', '.join(given)}: for --engine ray only; add --engine ray, or leave them out")
        return LocalEngine(args.parallel or default_parallel())
    from faea.launcher.engines.ray_engine import DEFAULT_RETRIES, RayEngine

    return RayEngine(
        address=args.address,
        parallel=args.parallel,
        results=args.results or "driver",
        retries=DEFAULT_RETRIES if args.retries is None else args.retries,
        memory_gb=args.memory_per_run,
        gpus=args.gpus_per_run,
    )


def cmd_batch(args: argparse.Namespace) -> int:
    from faea.launcher.batch import Progress, collect_finished, run_batch, select_tasks, summarize, write_summary
    from faea.launcher.run import RunRequest, choose_agent

    tasks = select_tasks(args.benchmark, args.tasks)
    seeds = args.seeds or [0]
    engine = _engine(args)  # before anything is created: --engine ray without Ray stops here
    out = _check_out(args.out)
    template = RunRequest(args.benchmark, tasks[0].id, 0, args.prompt, _settings(args), args.agent)
    _, notice = choose_agent(args.agent)
    if notice:
        print(f"faea: {notice}", file=sys.stderr)

    async def batch() -> None:
        async with engine:
            print(
                f"faea: {len(tasks)} tasks x {len(seeds)} seeds, {engine.capacity} at a time "
                f"({engine.name} engine), into {out}",
                file=sys.stderr,
            )
            await run_batch(
                template, tasks, seeds, out, engine.capacity, Progress(len(tasks) * len(seeds)), engine=engine
            )

    interrupted = False
    try:
        anyio.run(batch)
    except KeyboardInterrupt:
        interrupted = True
    rows = summarize(collect_finished(out, template, tasks, seeds)) if tasks else []
    if rows:
        md, csv_path = write_summary(rows, out, f"summary-{args.benchmark}")
        print(md.read_text(), end="")
        print(f"faea: summary in {md} and {csv_path}", file=sys.stderr)
    if interrupted:
        print(
            "faea: interrupted; finished tasks keep their results. Run the same command again to resume.",
            file=sys.stderr,
        )
        return 130
    return 0


def cmd_mcp_config(args: argparse.Namespace) -> int:
    check_task(args.benchmark, args.task)
    config = mcp_config(
        args.benchmark,
        args.task,
        seed=args.seed,
        max_tries=args.max_tries,
        out=Path(args.out).resolve() if args.out else None,
        step_timeout=args.step_timeout,
        allow_task_switch=args.allow_task_switch,
        max_episode_steps=args.max_episode_steps,
    )
    text = json.dumps(config, indent=2) + "\n"
    if args.output:
        Path(args.output).write_text(text)
        print(f"faea: wrote {args.output}; use: claude --mcp-config {args.output}", file=sys.stderr)
    else:
        print(text, end="")
    return 0


def cmd_debug(args: argparse.Namespace) -> int:
    from mcp.client.stdio import StdioServerParameters

    from faea.launcher.debug import repl

    check_task(args.benchmark, args.task)
    command, *rest = serve_args(
        args.benchmark, args.task, seed=args.seed, agent="human", out=Path(args.out), allow_task_switch=True
    )
    anyio.run(repl, StdioServerParameters(command=command, args=rest))
    return 0


def add_agent_commands(sub: argparse._SubParsersAction) -> None:
    from faea.launcher.batch import default_parallel

    benchmarks = ", ".join(benchmark_names())

    def agent_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--prompt", choices=VARIANTS, default="baseline", help="prompt variant (default baseline)")
        p.add_argument("--model", default=DEFAULT_MODEL)
        p.add_argument(
            "--agent",
            choices=["auto", "claude", "scripted"],
            default="auto",
            help="auto: Claude when an API key is configured, else the scripted agent",
        )
        p.add_argument("--max-turns", type=positive_int, default=200)
        p.add_argument("--max-tries", type=positive_int, help="resets allowed (the pilot prompt sets 10)")
        p.add_argument(
            "--max-episode-steps", type=episode_limit, help="control steps per try (default: the benchmark's)"
        )
        p.add_argument("--time-limit", type=positive_float, default=1800.0, help="seconds per task (default 1800)")
        p.add_argument("--max-budget", type=positive_float, default=10.0, help="USD per task (default 10)")
        p.add_argument("--coding-tools", action="store_true", help="also allow Bash/Read/Write/Edit (off by default)")
        p.add_argument("--out", default="runs", help="output root (default runs/)")

    run = sub.add_parser("run", help="run one agent session on one task")
    run.add_argument("--benchmark", required=True, help=f"one of: {benchmarks}")
    run.add_argument("--task", required=True)
    run.add_argument("--seed", type=non_negative_int, default=0)
    agent_args(run)
    run.set_defaults(func=cmd_run)

    batch = sub.add_parser("batch", help="run many tasks (suite, list or glob) x seeds, resumable")
    batch.add_argument("--benchmark", required=True, help=f"one of: {benchmarks}")
    batch.add_argument("--tasks", nargs="+", default=["all"], help="'all', suite names, task ids or globs")
    batch.add_argument("--seeds", nargs="+", type=non_negative_int, help="seeds per task (default: 0)")
    batch.add_argument(
        "--parallel",
        type=positive_int,
        help=f"runs at a time (default: local {default_parallel()}, cores/2; ray: the cluster's CPUs)",
    )
    batch.add_argument(
        "--engine",
        choices=["local", "ray"],
        default="local",
        help="where runs execute (default local; see docs/scale.md)",
    )
    ray = batch.add_argument_group("ray engine (docs/scale.md)")
    ray.add_argument("--address", help="the Ray cluster to join (e.g. HEAD:6379, or auto); default: start one here")
    ray.add_argument(
        "--results",
        choices=["driver", "shared"],
        help="driver (default): each run's folder comes back to this machine; shared: --out is one path on every node",
    )
    ray.add_argument(
        "--retries", type=non_negative_int, help="times a run lost with its worker or node is run again (default 3)"
    )
    ray.add_argument("--memory-per-run", type=positive_float, help="GB reserved per run (default: the benchmark's)")
    ray.add_argument(
        "--gpus-per-run", type=non_negative_float, help="GPU share per run (default: ManiSkill 0.25 where GPUs exist)"
    )
    agent_args(batch)
    batch.set_defaults(func=cmd_batch)

    config = sub.add_parser("mcp-config", help="write an MCP config for `claude --mcp-config` for one task")
    config.add_argument("--benchmark", required=True, help=f"one of: {benchmarks}")
    config.add_argument("--task", required=True)
    config.add_argument("--seed", type=non_negative_int, default=0)
    config.add_argument("--max-tries", type=positive_int)
    config.add_argument("--max-episode-steps", type=episode_limit)
    config.add_argument("--out", help="where the server writes its sessions (default: runs/ under the agent's cwd)")
    config.add_argument("--step-timeout", type=positive_float, help="seconds before a simulator call is a hang")
    config.add_argument("--allow-task-switch", action="store_true", help="let reset(task=...) switch tasks")
    config.add_argument("-o", "--output", help="file to write (default: stdout)")
    config.set_defaults(func=cmd_mcp_config)

    debug = sub.add_parser("debug", help="explore a task by hand through the same tools")
    debug.add_argument("--benchmark", required=True, help=f"one of: {benchmarks}")
    debug.add_argument("--task", required=True)
    debug.add_argument("--seed", type=non_negative_int, default=0)
    debug.add_argument("--out", default="runs")
    debug.set_defaults(func=cmd_debug)
