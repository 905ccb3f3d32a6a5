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
from faea.cli.arguments import (
    add_condition_args,
    episode_limit,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
)
from faea.prompts import VARIANTS


def _settings(args: argparse.Namespace, perturb: object = None) -> AgentSettings:
    """The run's settings; `perturb` is one point of a batch's --perturb grid (run: args.perturb)."""
    perturb = args.perturb if perturb is None else perturb
    return AgentSettings(
        model=args.model,
        max_turns=args.max_turns,
        max_tries=args.max_tries,
        time_limit_s=args.time_limit,
        max_budget_usd=args.max_budget,
        coding_tools=args.coding_tools,
        max_episode_steps=args.max_episode_steps,
        perturb=perturb.label() if perturb is not None and perturb.active else None,  # type: ignore[attr-defined]
        observation=args.observation,
        safety=args.safety.label() if args.safety is not None and args.safety.active else None,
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


def _manifest(args: argparse.Namespace, tasks: list, seeds: list[int], agent: str) -> dict:
    """What the batch was asked to do, for its report: the denominator and the header."""
    from faea.launcher.report import commit_of
    from faea.server.files import now

    return {
        "benchmark": args.benchmark,
        "tasks": [t.id for t in tasks],
        "seeds": seeds,
        "agent": agent,
        "model": args.model if agent == "claude" else None,
        "prompt": args.prompt,
        "limits": {
            "max_turns": args.max_turns,
            "max_tries": args.max_tries,
            "time_limit_s": args.time_limit,
            "max_budget_usd": args.max_budget,
            "max_episode_steps": args.max_episode_steps,
        },
        "started_at": now(),
        "commit": commit_of(Path(__file__).parent),
    }


def cmd_batch(args: argparse.Namespace) -> int:
    from faea.launcher.batch import select_tasks
    from faea.launcher.run import choose_agent
    from faea.launcher.sweep import write_sweep

    tasks = select_tasks(args.benchmark, args.tasks)
    seeds = args.seeds or [0]
    engine = _engine(args)  # before anything is created: --engine ray without Ray stops here
    out = _check_out(args.out)
    grid = args.perturb if args.perturb and len(args.perturb) > 1 else None
    points = grid or [args.perturb[0] if args.perturb else None]
    agent, notice = choose_agent(args.agent)
    if notice:
        print(f"faea: {notice}", file=sys.stderr)
    sweep = _Sweep(args, tasks, seeds, agent, out, points, grid is not None)
    interrupted = False
    try:
        anyio.run(sweep.run, engine)
    except KeyboardInterrupt:
        interrupted = True
    for index in range(len(points)):  # settings an interrupt left unreported: their reports show what is on disk
        sweep.report(index)
    if grid:
        md, csv_path, svg = write_sweep(sweep.finished, out, f"robustness-{args.benchmark}")
        print(md.read_text(), end="")
        print(f"faea: success against the perturbation in {md}, {csv_path} and {svg}", file=sys.stderr)
    if interrupted:
        print(
            "faea: interrupted; finished tasks keep their results. Run the same command again to resume.",
            file=sys.stderr,
        )
        return 130
    return 0


class _Sweep:
    """`faea batch`'s runs: one batch per perturbation setting (one setting without a --perturb
    grid), each into its own folder with its manifest and report, all on one engine (entered once,
    so a local engine's warm workers serve every setting)."""

    def __init__(
        self, args: argparse.Namespace, tasks: list, seeds: list[int], agent: str, out: Path, points: list, grid: bool
    ) -> None:
        self.args, self.tasks, self.seeds, self.agent, self.out = args, tasks, seeds, agent, out
        self.points, self.grid = points, grid
        self._prepared: dict[int, tuple[Path, dict[str, Any]]] = {}
        self._reported: set[int] = set()
        self.finished: list[tuple[Any, list[dict[str, Any]]]] = []  # (setting, its runs), in grid order

    def prepare(self, index: int) -> tuple[Path, dict[str, Any]]:
        """Setting `index`'s folder, with its manifest written (once, when the setting is first reached)."""
        from faea.launcher.report import MANIFEST
        from faea.launcher.sweep import point_folder
        from faea.server.files import write_json

        point = self.points[index]
        if index not in self._prepared:
            folder = point_folder(self.out, point) if self.grid else self.out
            folder.mkdir(parents=True, exist_ok=True)
            manifest = {
                **_manifest(self.args, self.tasks, self.seeds, self.agent),
                "perturbation": point.label() if point is not None else None,
            }
            write_json(folder / MANIFEST, manifest)
            self._prepared[index] = (folder, manifest)
        return self._prepared[index]

    async def run(self, engine: Any) -> None:
        from faea.launcher.batch import Progress, run_batch
        from faea.launcher.run import RunRequest

        args, tasks, seeds = self.args, self.tasks, self.seeds
        async with engine:
            sweep = f" at {len(self.points)} perturbation settings" if self.grid else ""
            print(
                f"faea: {len(tasks)} tasks x {len(seeds)} seeds{sweep}, {engine.capacity} at a time "
                f"({engine.name} engine), into {self.out}",
                file=sys.stderr,
            )
            for index, point in enumerate(self.points):
                folder, _ = self.prepare(index)
                template = RunRequest(args.benchmark, tasks[0].id, 0, args.prompt, _settings(args, point), args.agent)
                progress = Progress(len(tasks) * len(seeds))
                await run_batch(template, tasks, seeds, folder, engine.capacity, progress, engine=engine)
                self.report(index)

    def report(self, index: int) -> None:
        """Write setting `index`'s report (once) and print its summary; add its runs to the sweep."""
        from faea.launcher.report import write_report
        from faea.launcher.sweep import sweep_metas

        if index in self._reported:
            return
        self._reported.add(index)
        folder, manifest = self.prepare(index)
        written = write_report(folder, manifest)
        print(written["markdown"].read_text().split("## Runs that did not succeed")[0], end="")
        print(
            f"faea: report in {written['html']} and {written['markdown']}; every run in {written['runs_csv']}",
            file=sys.stderr,
        )
        self.finished.append((self.points[index], sweep_metas(folder, manifest)))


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
        **_settings_conditions(args),
    )
    text = json.dumps(config, indent=2) + "\n"
    if args.output:
        Path(args.output).write_text(text)
        print(f"faea: wrote {args.output}; use: claude --mcp-config {args.output}", file=sys.stderr)
    else:
        print(text, end="")
    return 0


def cmd_audit(args: argparse.Namespace) -> int:
    from faea.launcher.audit import audit_runs
    from faea.server.files import write_json

    reports = audit_runs([Path(p) for p in args.runs])
    if not reports:
        print(f"faea: no run folders (meta.json + tool_calls.jsonl) in {' '.join(args.runs)}", file=sys.stderr)
        return 2
    for report in reports:
        if args.write:
            meta_path = Path(report.run) / "meta.json"
            meta = json.loads(meta_path.read_text())
            write_json(meta_path, {**meta, "audit": report.summary()})
        if args.json:
            print(json.dumps(report.as_dict()))
            continue
        print(f"{'PASS' if report.passed else 'FLAG'} {report.run}")
        for finding in report.findings:
            calls = ", ".join(str(e.get("call")) for e in finding.evidence[:12] if e.get("call") is not None)
            more = f" (+{len(finding.evidence) - 12} more)" if len(finding.evidence) > 12 else ""
            print(f"  {finding.check}: {finding.message}" + (f" [calls {calls}{more}]" if calls else ""))
    flagged = sum(not r.passed for r in reports)
    print(f"faea: {len(reports)} runs audited, {flagged} flagged", file=sys.stderr)
    return 1 if flagged else 0


def _settings_conditions(args: argparse.Namespace) -> dict[str, str | None]:
    return {
        "perturb": args.perturb.label() if args.perturb is not None and args.perturb.active else None,
        "observation": args.observation if args.observation != "state" else None,
        "safety": args.safety.label() if args.safety is not None and args.safety.active else None,
    }


def cmd_debug(args: argparse.Namespace) -> int:
    import time

    from mcp.client.stdio import StdioServerParameters

    from faea.launcher.debug import repl

    check_task(args.benchmark, args.task)
    slug = args.task.replace("/", "_")
    session_dir = _check_out(args.out) / f"debug-{args.benchmark}-{slug}-{time.strftime('%Y%m%d-%H%M%S')}"
    command, *rest = serve_args(
        args.benchmark, args.task, seed=args.seed, agent="human", session_dir=session_dir, allow_task_switch=True
    )
    print(f"faea: this session's files go to {session_dir}", file=sys.stderr)
    repl(StdioServerParameters(command=command, args=rest), session_dir)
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
        add_condition_args(p, grid=p.prog.endswith("batch"))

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
    add_condition_args(config)
    config.add_argument("-o", "--output", help="file to write (default: stdout)")
    config.set_defaults(func=cmd_mcp_config)

    audit = sub.add_parser(
        "audit", help="flag brute force, reads of simulator internals, unsupported claims and budget overruns"
    )
    audit.add_argument("runs", nargs="+", help="run folders, server session folders, or a batch's output root")
    audit.add_argument("--json", action="store_true", help="one JSON object per run, with all the evidence")
    audit.add_argument("--write", action="store_true", help="also store the verdict in each run's meta.json (audit)")
    audit.set_defaults(func=cmd_audit)

    debug = sub.add_parser("debug", help="explore a task by hand through the same tools")
    debug.add_argument("--benchmark", required=True, help=f"one of: {benchmarks}")
    debug.add_argument("--task", required=True)
    debug.add_argument("--seed", type=non_negative_int, default=0)
    debug.add_argument("--out", default="runs")
    debug.set_defaults(func=cmd_debug)
