"""`faea batch`: many tasks x seeds (x perturbation settings), on the local or the Ray engine."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import anyio

from faea.adapters.registry import benchmark_names
from faea.cli.agent_commands import add_agent_args, check_out, settings_of
from faea.cli.arguments import (
    add_view_args,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    view_port_of,
)
from faea.contract.errors import FaeaError


def _engine(args: argparse.Namespace) -> Any:
    """The engine `faea batch` runs on; `--engine ray` fails here, before anything starts, without Ray."""
    from faea.launcher.batch import default_parallel
    from faea.launcher.engines import LocalEngine

    if args.engine == "local":
        refuse_ray_only(args)
        return LocalEngine(args.parallel or default_parallel())
    return ray_engine(args)


def refuse_ray_only(args: argparse.Namespace) -> None:
    ray_only = {"--address": args.address, "--results": args.results, "--retries": args.retries}
    ray_only |= {"--memory-per-run": args.memory_per_run, "--gpus-per-run": args.gpus_per_run}
    given = [flag for flag, value in ray_only.items() if value is not None]
    if given:
        raise FaeaError(f"{', '.join(given)}: for --engine ray only; add --engine ray, or leave them out")


def ray_engine(args: argparse.Namespace, **job: Any) -> Any:
    """`--engine ray` with its options (`job`: what each Ray task runs, when not an agent's run)."""
    from faea.launcher.engines.ray_engine import DEFAULT_RETRIES, RayEngine

    return RayEngine(
        address=args.address,
        parallel=args.parallel,
        results=args.results or "driver",
        retries=DEFAULT_RETRIES if args.retries is None else args.retries,
        memory_gb=args.memory_per_run,
        gpus=args.gpus_per_run,
        **job,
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
        "model": args.model if agent != "scripted" else None,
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


def _warn_about_others(out: Path, benchmark: str, tasks: list, seeds: list[int]) -> None:
    """Say so when the batch's folder holds runs this batch did not plan (its report leaves them out)."""
    from faea.launcher.report import planned_runs, run_folders

    planned = set(planned_runs({"benchmark": benchmark, "tasks": [t.id for t in tasks], "seeds": seeds}))
    others = [key for key in run_folders(out) if key not in planned]
    if others:
        print(
            f"faea: {out} already holds {len(others)} run(s) this batch does not plan (e.g. {'/'.join(map(str, others[0]))}); "
            "its report counts only the runs it plans. Give --out a folder of its own to keep batches apart.",
            file=sys.stderr,
        )


def cmd_batch(args: argparse.Namespace) -> int:
    from faea.launcher.batch import select_tasks
    from faea.launcher.interrupts import STOPPING, run_interruptibly
    from faea.launcher.run import check_host, choose_agent
    from faea.launcher.sweep import write_sweep

    tasks = select_tasks(args.benchmark, args.tasks)
    seeds = args.seeds or [0]
    engine = _engine(args)  # before anything is created: --engine ray without Ray stops here
    if view_port_of(args) is not None and engine.name != "local":
        raise FaeaError(
            "--view is for the local engine (its runs share this process); view a Ray batch's "
            "folder with `faea view FOLDER`"
        )
    out = check_out(args.out or f"runs/batch-{time.strftime('%Y%m%d-%H%M%S')}")
    _warn_about_others(out, args.benchmark, tasks, seeds)
    grid = args.perturb if args.perturb and len(args.perturb) > 1 else None
    points = grid or [args.perturb[0] if args.perturb else None]
    agents = []
    for asked in args.agent:
        agent, notice = choose_agent(asked)
        for said in (notice, check_host(agent, settings_of(args, points[0], args.tools[0]))):  # cannot run: stop here
            if said:
                print(f"faea: {agent}: {said}", file=sys.stderr)
        agents.append(agent)
    settings = [(point, tier, agent) for point in points for tier in args.tools for agent in agents]
    sweep = _Sweep(args, tasks, seeds, out, settings, grid is not None)
    interrupted = False
    try:
        run_interruptibly(sweep.run, engine, notice=STOPPING)
    except KeyboardInterrupt:
        interrupted = True
    for index in range(len(settings)):  # settings an interrupt left unreported: their reports show what is on disk
        sweep.report(index)
    for tier, agent in [(t, a) for t in args.tools for a in agents] if grid else ():
        finished = [(point, metas) for (point, at, by), metas in sweep.finished if (at, by) == (tier, agent)]
        name = f"robustness-{args.benchmark}" + (f"-{tier}" if len(args.tools) > 1 else "")
        name += f"-{agent}" if len(agents) > 1 else ""
        md, csv_path, svg = write_sweep(finished, out, name)
        print(md.read_text(), end="")
        print(f"faea: success against the perturbation in {md}, {csv_path} and {svg}", file=sys.stderr)
    if len(args.tools) > 1 or len(agents) > 1:
        from faea.launcher.compare_page import write_comparison

        compared = write_comparison([sweep.prepare(i)[0] for i in range(len(settings))], out)
        print(compared["markdown"].read_text(), end="")
        what = " and ".join(w for w, n in (("tool tiers", len(args.tools)), ("agents", len(agents))) if n > 1)
        print(f"faea: the {what} compared in {compared['html']} and {compared['markdown']}", file=sys.stderr)
    if interrupted:
        again = "" if args.out else f" with --out {out}"
        print(
            f"faea: interrupted; finished tasks keep their results. Run the same command again{again} to resume.",
            file=sys.stderr,
        )
        return 130
    return 0


class _Sweep:
    """`faea batch`'s runs: one batch per setting (a perturbation, a tool tier and an agent; one setting
    without a --perturb, --tools or --agent grid), each into its own folder with its manifest and report,
    all on one engine (entered once, so a local engine's warm workers serve every setting)."""

    def __init__(
        self, args: argparse.Namespace, tasks: list, seeds: list[int], out: Path, points: list, grid: bool
    ) -> None:
        self.args, self.tasks, self.seeds, self.out = args, tasks, seeds, out
        self.points, self.grid = points, grid  # (perturbation, tool tier, agent) per setting; grid: perturbations
        self.tiers = len({tier for _, tier, _ in points}) > 1
        self.agents = len({agent for _, _, agent in points}) > 1
        self._prepared: dict[int, tuple[Path, dict[str, Any]]] = {}
        self._reported: set[int] = set()
        self.finished: list[tuple[Any, list[dict[str, Any]]]] = []  # (setting, its runs), in grid order
        self.current = 0  # the setting that runs

    def prepare(self, index: int) -> tuple[Path, dict[str, Any]]:
        """Setting `index`'s folder, with its manifest written (once, when the setting is first reached)."""
        from faea.launcher.report import MANIFEST
        from faea.launcher.sweep import point_folder
        from faea.server.files import write_json

        point, tier, agent = self.points[index]
        if index not in self._prepared:
            folder = point_folder(self.out, point) if self.grid else self.out
            folder = folder / f"tools-{tier}" if self.tiers else folder
            folder = folder / f"agent-{agent}" if self.agents else folder
            folder.mkdir(parents=True, exist_ok=True)
            manifest = {
                **_manifest(self.args, self.tasks, self.seeds, agent),
                "perturbation": point.label() if point is not None else None,
                "tools": tier,
            }
            write_json(folder / MANIFEST, manifest)
            self._prepared[index] = (folder, manifest)
        return self._prepared[index]

    async def run(self, engine: Any) -> None:
        tasks, seeds = self.tasks, self.seeds
        async with engine, anyio.create_task_group() as background:
            sweep = f" at {len(self.points)} settings" if self.grid or self.tiers or self.agents else ""
            print(
                f"faea: {len(tasks)} tasks x {len(seeds)} seeds{sweep}, {engine.capacity} at a time "
                f"({engine.name} engine), into {self.out}",
                file=sys.stderr,
            )
            view = self._live_view(engine, background)
            try:
                for index in range(len(self.points)):
                    await self._run_point(index, engine)
            finally:
                if view is not None:
                    with anyio.CancelScope(shield=True):
                        await view.stop()
                background.cancel_scope.cancel()

    async def _run_point(self, index: int, engine: Any) -> None:
        from faea.launcher.batch import Progress, run_batch
        from faea.launcher.run import RunRequest

        args, tasks, seeds = self.args, self.tasks, self.seeds
        folder, _ = self.prepare(index)
        self.current = index
        point, tier, agent = self.points[index]
        settings = settings_of(args, point, tier)
        template = RunRequest(args.benchmark, tasks[0].id, 0, args.prompt, settings, agent, args.failure_videos)
        progress = Progress(len(tasks) * len(seeds))
        await run_batch(template, tasks, seeds, folder, engine.capacity, progress, engine=engine)
        self.report(index)

    def _live_view(self, engine: Any, background: Any) -> Any:
        """With --view, one page for the whole batch: every in-process run's session, live, and the
        overview of the setting that runs (docs/view.md)."""
        port = view_port_of(self.args)
        if port is None:
            return None
        from faea.launcher.view_folder import batch_overview
        from faea.server.live.hub import LiveHub
        from faea.server.live.web import ViewServer, bind, view_app

        engine.live = LiveHub()
        listener = bind(port)

        def overview() -> dict[str, Any]:
            folder, manifest = self.prepare(self.current)
            return batch_overview(folder, manifest, engine.capacity)

        view = ViewServer(
            view_app(engine.live, lambda: listener.getsockname()[1], overview=overview), listener, [engine.live]
        )
        background.start_soon(view.serve)
        return view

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


def add_batch_command(sub: argparse._SubParsersAction) -> None:
    from faea.launcher.batch import default_parallel

    batch = sub.add_parser("batch", help="run many tasks (suite, list or glob) x seeds, resumable")
    add_selection_args(batch)
    batch.add_argument(
        "--parallel",
        type=positive_int,
        help=f"runs at a time (default: local {default_parallel()}, cores/2; ray: the cluster's CPUs)",
    )
    add_engine_args(batch)
    add_agent_args(batch)
    add_view_args(batch)
    batch.set_defaults(func=cmd_batch)


def add_selection_args(parser: argparse.ArgumentParser) -> None:
    """--benchmark, --tasks and --seeds: what a batch (or `faea eval`) runs."""
    parser.add_argument("--benchmark", required=True, help=f"one of: {', '.join(benchmark_names())}")
    parser.add_argument("--tasks", nargs="+", default=["all"], help="'all', suite names, task ids or globs")
    parser.add_argument("--seeds", nargs="+", type=non_negative_int, help="seeds per task (default: 0)")


def add_engine_args(parser: argparse.ArgumentParser) -> None:
    """--engine and the Ray engine's options (`faea batch`, `faea eval`)."""
    parser.add_argument(
        "--engine",
        choices=["local", "ray"],
        default="local",
        help="where runs execute (default local; see docs/scale.md)",
    )
    ray = parser.add_argument_group("ray engine (docs/scale.md)")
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
