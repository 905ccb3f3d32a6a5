"""The `faea` command: serve a task over MCP, list tasks, replay, check adapters; run agents (launcher)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from faea.adapters.base import UnknownTaskError
from faea.adapters.registry import BenchmarkUnavailableError, UnknownBenchmarkError, benchmark_names, get_benchmark
from faea.launcher.batch import SelectionError
from faea.prompts import UnknownPromptError


def _fail(message: str, code: int = 2) -> int:
    print(f"faea: {message}", file=sys.stderr)
    return code


def _check_task(benchmark: str, task: str) -> None:
    """Fail at start-up, listing the valid choices, rather than on the first tool call."""
    from faea.adapters.base import find_task

    find_task(get_benchmark(benchmark).tasks(), task, benchmark)


def cmd_serve(args: argparse.Namespace) -> int:
    from faea.server.session import ServerConfig
    from faea.server.tools import build_server

    _check_task(args.benchmark, args.task)
    session_dir = Path(args.session_dir) if args.session_dir else None
    if session_dir is not None:
        if args.transport != "stdio":
            return _fail("--session-dir is for stdio (one session); over HTTP each session gets a folder under --out")
        if (session_dir / "meta.json").exists():
            return _fail(f"{session_dir} already holds a session (meta.json); choose an empty folder")
    config = ServerConfig(
        benchmark=args.benchmark,
        task=args.task,
        seed=args.seed,
        out_root=Path(args.out),
        allow_task_switch=args.allow_task_switch,
        step_timeout=args.step_timeout,
        agent=args.agent,
        max_tries=args.max_tries,
        session_dir=session_dir,
    )
    if args.transport == "stdio":
        build_server(config, max_sessions=1, prewarm=True, exit_on_signal=True).run("stdio")
    else:
        app = build_server(config, max_sessions=args.max_sessions, idle_timeout=args.idle_timeout)
        print(f"faea: serving {args.benchmark}/{args.task} on http://{args.host}:{args.port}/mcp", file=sys.stderr)
        app.run(
            "streamable-http",
            host=args.host,
            port=args.port,
            max_sessions=args.max_sessions,
            session_idle_timeout=args.idle_timeout,
        )
    return 0


def cmd_tasks(args: argparse.Namespace) -> int:
    tasks = get_benchmark(args.benchmark).tasks()
    if args.json:
        print(json.dumps([task.__dict__ for task in tasks], indent=2))
        return 0
    width = max(len(t.id) for t in tasks)
    for task in tasks:
        print(f"{task.id:<{width}}  {task.suite:<10}  {task.instruction}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from faea.server.replay import EpisodeFormatError, load_episode, replay

    try:
        episode = load_episode(Path(args.episode))
    except EpisodeFormatError as exc:
        return _fail(str(exc))
    report = replay(episode, video=Path(args.video) if args.video else None, camera=args.camera)
    print(json.dumps(report))
    return 0 if report["success"] else 1


def cmd_check(args: argparse.Namespace) -> int:
    from faea.adapters.conformance import UNAVAILABLE, check_benchmark

    names = [args.benchmark] if args.benchmark else benchmark_names()
    failed = 0
    for name in names:
        try:
            report = check_benchmark(name, tasks=args.task or None)
        except BenchmarkUnavailableError as exc:  # the whole simulator is not installed: say so, go on
            print(f"{name}: skipped, {exc}")
            continue
        for task, problems in report.items():
            if problems and all(p.startswith(UNAVAILABLE) for p in problems):
                print(f"{name}/{task}: skipped, {problems[0]}")
                continue
            failed += bool(problems)
            print(f"{name}/{task}: " + ("ok" if not problems else "FAIL: " + "; ".join(problems)))
    return 1 if failed else 0


def cmd_solve(args: argparse.Namespace) -> int:
    import anyio

    from faea.launcher.scripted import solve_over_stdio

    report = anyio.run(
        lambda: solve_over_stdio(args.benchmark, args.task, seed=args.seed, out=Path(args.out), video=not args.no_video)
    )
    print(json.dumps(report))
    return 0 if report["success"] else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="faea", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def add_task_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--benchmark", required=True, help=f"one of: {', '.join(benchmark_names())}")
        p.add_argument("--task", required=True, help="task id (see `faea tasks --benchmark B`)")
        p.add_argument("--seed", type=int, default=0, help="episode seed / init-state index (default 0)")
        p.add_argument("--out", default="runs", help="root folder for session outputs (default runs/)")

    serve = sub.add_parser("serve", help="serve one task's simulator over MCP")
    add_task_args(serve)
    serve.add_argument("--transport", choices=["stdio", "http"], default="stdio")
    serve.add_argument("--host", default="127.0.0.1", help="HTTP bind address (default loopback only)")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--max-sessions", type=int, default=4, help="HTTP: simulators alive at once (default 4)")
    serve.add_argument("--idle-timeout", type=float, default=1800.0, help="HTTP: close sessions idle this long (s)")
    serve.add_argument("--allow-task-switch", action="store_true", help="let reset(task=...) switch tasks")
    serve.add_argument("--step-timeout", type=float, default=120.0, help="seconds before a simulator call is a hang")
    serve.add_argument("--agent", default="unknown", help="who drives this session (written to meta.json)")
    serve.add_argument("--max-tries", type=int, help="refuse resets after this many tries (default: no limit)")
    serve.add_argument("--session-dir", help="stdio: write the session's files into this folder (not under --out)")
    serve.set_defaults(func=cmd_serve)

    tasks = sub.add_parser("tasks", help="list a benchmark's tasks")
    tasks.add_argument("--benchmark", required=True, help=f"one of: {', '.join(benchmark_names())}")
    tasks.add_argument("--json", action="store_true")
    tasks.set_defaults(func=cmd_tasks)

    rep = sub.add_parser("replay", help="re-run an episode.json in a fresh simulator; exit 0 if success reproduces")
    rep.add_argument("episode")
    rep.add_argument("--video", help="also film the replay into this mp4")
    rep.add_argument("--camera", help="camera for --video (default: the first the adapter offers)")
    rep.set_defaults(func=cmd_replay)

    check = sub.add_parser("check", help="run the adapter conformance check")
    check.add_argument("--benchmark", help="only this benchmark (default: every installed one)")
    check.add_argument("--task", action="append", help="only these tasks (repeatable)")
    check.set_defaults(func=cmd_check)

    solve = sub.add_parser("solve", help="run the scripted agent on one task through `faea serve` over stdio")
    add_task_args(solve)
    solve.add_argument("--no-video", action="store_true")
    solve.set_defaults(func=cmd_solve)

    from faea.launcher.commands import add_commands

    add_commands(sub, ", ".join(benchmark_names()))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (
        UnknownBenchmarkError,
        UnknownTaskError,
        BenchmarkUnavailableError,
        UnknownPromptError,
        SelectionError,
    ) as exc:
        return _fail(str(exc))
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
