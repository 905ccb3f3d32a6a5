"""`faea serve`, `tasks`, `replay`, `check`, `solve`: the simulator side of the command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from faea.adapters.registry import BenchmarkUnavailableError, benchmark_names, check_task, get_benchmark
from faea.cli.arguments import (
    add_condition_args,
    add_task_args,
    add_view_args,
    add_view_linger_arg,
    episode_limit,
    fail,
    port,
    positive_float,
    positive_int,
    tool_tier,
    view_port_of,
)
from faea.contract.errors import UnknownNameError


def server_config(args: argparse.Namespace) -> Any:
    """The `ServerConfig` of `faea serve`'s arguments (also what a batch builds its in-process server from)."""
    from faea.server.session.session import ServerConfig

    return ServerConfig(
        benchmark=args.benchmark,
        task=args.task,
        seed=args.seed,
        out_root=Path(args.out),
        allow_task_switch=args.allow_task_switch,
        step_timeout=args.step_timeout,
        agent=args.agent,
        max_tries=args.max_tries,
        max_episode_steps=args.max_episode_steps,
        session_dir=Path(args.session_dir) if args.session_dir else None,
        observation=args.observation,
        perturbation=args.perturb,
        safety=args.safety,
        view_port=view_port_of(args),
        tools=args.tools,
    )


def cmd_serve(args: argparse.Namespace) -> int:
    from faea.server.http.auth import http_security
    from faea.server.http.transport import serve_http, serve_stdio

    check_task(args.benchmark, args.task)
    if args.observation == "vision" and not getattr(get_benchmark(args.benchmark), "depth_cameras", False):
        return fail(
            f"{args.benchmark} has no depth cameras, so it cannot serve --observation vision; "
            "metaworld, libero, robosuite and maniskill can"
        )
    if args.tools == "skills" and args.observation == "vision":
        return fail("the skill tier plans from privileged state: serve --tools skills with --observation state")
    security = None
    if args.transport == "http":  # refused here, before anything listens, when it would not be safe
        security = http_security(args.host, args.auth_token_file, args.allowed_host, args.allowed_origin)
    elif args.auth_token_file or args.allowed_host or args.allowed_origin:
        return fail("--auth-token-file, --allowed-host and --allowed-origin are for --transport http")
    config = server_config(args)
    if config.view_port:  # a fixed port that is taken is refused here, before anything is served
        from faea.server.live.web import bind

        try:
            bind(config.view_port).close()
        except OSError as exc:
            return fail(str(exc))
    session_dir = config.session_dir
    if session_dir is not None:
        if args.transport != "stdio":
            return fail("--session-dir is for stdio (one session); over HTTP each session gets a folder under --out")
        if session_dir.exists() and any(session_dir.iterdir()):
            return fail(f"{session_dir} already holds files (a session?); choose an empty or new folder")
    if security is None:
        serve_stdio(config)
    else:
        serve_http(config, args, security)
    return 0


def cmd_tasks(args: argparse.Namespace) -> int:
    from faea.skills import covers

    tasks = get_benchmark(args.benchmark).tasks()
    if args.json:
        rows = [{**task.__dict__, "scripted": covers(args.benchmark, task.id, task.instruction)} for task in tasks]
        print(json.dumps(rows, indent=2))
        return 0
    width = max(len("task"), *(len(t.id) for t in tasks))
    suite_width = max(len("suite"), *(len(t.suite) for t in tasks))
    print(f"{'task':<{width}}  {'suite':<{suite_width}}  scripted  instruction")
    for task in tasks:
        scripted = "yes" if covers(args.benchmark, task.id, task.instruction) else "-"
        needs = f"  [needs {task.needs}]" if task.needs else ""
        print(f"{task.id:<{width}}  {task.suite:<{suite_width}}  {scripted:<8}  {task.instruction}{needs}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    import anyio

    from faea.server.replay import UnknownCameraError, claimed_digest_near, replay
    from faea.server.session.episode import EpisodeFormatError, find_episode, load_episode
    from faea.server.worker.handle import WorkerError

    path = Path(args.episode)
    if path.suffix in (".hdf5", ".h5"):
        return _replay_demos(path, args.demo)
    episode_path = find_episode(path, args.try_index)
    episode = load_episode(episode_path)  # exit 2 with the reason when it is not a valid episode
    try:
        check_task(episode["benchmark"], episode["task"])
    except UnknownNameError as exc:  # not an episode of anything this installation has
        raise EpisodeFormatError(f"{path}: {exc}") from None
    claimed = claimed_digest_near(episode_path, episode)
    video = Path(args.video) if args.video else None
    try:
        report = anyio.run(lambda: replay(episode, video=video, camera=args.camera, claimed_digest=claimed))
    except UnknownCameraError as exc:
        return fail(str(exc))
    except WorkerError as exc:  # the simulator crashed or hung: the success was not reproduced
        return fail(f"the replay did not finish: {exc}", code=1)
    print(json.dumps(report))
    for difference in report["differences"]:
        print(f"faea: the replay does not reproduce the episode: {difference}", file=sys.stderr)
    if report["reproduced"] and "try" in report:
        print(
            f"faea: try {report['try']} ({report['outcome']}) reproduces: the replay ends in the same state",
            file=sys.stderr,
        )
    return 0 if report["reproduced"] else 1


def _replay_demos(path: Path, demo: str | None) -> int:
    """An exported HDF5 file: each demo's native actions from its first state, in a fresh simulator."""
    import anyio

    from faea.export.verify import demo_names, replay_demo

    if not path.is_file():
        return fail(f"{path}: no such file")
    names = demo_names(path)
    if demo is not None and demo not in names:
        return fail(f"{path} has no {demo}; it has {', '.join(names)}")
    reports = [anyio.run(lambda name=name: replay_demo(path, name)) for name in ([demo] if demo else names)]
    for report in reports:
        print(json.dumps(report))
    return 0 if all(r["success"] for r in reports) else 1


def cmd_check(args: argparse.Namespace) -> int:
    from faea.adapters.conformance import UNAVAILABLE, check_benchmark

    names = [args.benchmark] if args.benchmark else benchmark_names()
    counts = {"ok": 0, "failed": 0, "skipped": 0}
    for name in names:
        try:
            report = check_benchmark(name, tasks=args.task or None, wrap=None if args.quiet else _bar(name))
        except BenchmarkUnavailableError as exc:  # the whole simulator is not installed: say so, go on
            print(f"{name}: skipped, {exc}")
            counts["skipped"] += 1
            continue
        for task, problems in report.items():
            if problems and all(p.startswith(UNAVAILABLE) for p in problems):
                print(f"{name}/{task}: skipped, {problems[0]}")
                counts["skipped"] += 1
                continue
            counts["failed" if problems else "ok"] += 1
            print(f"{name}/{task}: " + ("ok" if not problems else "FAIL: " + "; ".join(problems)))
    print(f"{counts['ok']} ok, {counts['failed']} failed, {counts['skipped']} skipped")
    return 1 if counts["failed"] else 0


def _bar(name: str) -> Any:
    from tqdm import tqdm

    return lambda ids: tqdm(ids, desc=f"checking {name}", unit="task", leave=False)


def cmd_solve(args: argparse.Namespace) -> int:
    """The scripted agent over stdio, its session folder where `faea run` puts a run's
    (``<out>/<benchmark>/<task>/seed-<S>``, ``.run-2``, ... when taken; docs/layouts.md)."""
    import anyio

    from faea.launcher.run import RunRequest, fresh_folder, task_folder
    from faea.launcher.scripted import solve_over_stdio
    from faea.launcher.view_linger import lingering_view

    check_task(args.benchmark, args.task)
    folder = fresh_folder(task_folder(Path(args.out), RunRequest(args.benchmark, args.task, args.seed)))
    port = view_port_of(args, fixed=True, announce=False)  # the server prints its view: line on this terminal
    keeper = lingering_view(port, folder, args.view_linger)
    serve = {"max_episode_steps": args.max_episode_steps, "view_port": port}
    try:
        report = anyio.run(
            lambda: solve_over_stdio(
                args.benchmark, args.task, seed=args.seed, session_dir=folder, video=not args.no_video,
                tools=args.tools, max_tries=args.max_tries, **serve,
            )
        )  # fmt: skip
    except KeyboardInterrupt:
        keeper.stop()
        print(f"faea: interrupted; what was written is in {folder}", file=sys.stderr)
        return 130
    print(json.dumps({**report, "output_dir": str(folder)}))
    print(f"faea: results in {folder}", file=sys.stderr)
    return keeper.linger(0 if report["success"] else 1)


def _add_serve_args(serve: argparse.ArgumentParser) -> None:
    """`faea serve`'s options: the task, the transport and its security, limits, conditions."""
    add_task_args(serve)
    serve.add_argument("--transport", choices=["stdio", "http"], default="stdio")
    serve.add_argument(
        "--host",
        default="127.0.0.1",
        help="HTTP bind address (default loopback only; any other address needs a token, see docs/security.md)",
    )
    serve.add_argument("--port", type=port, default=8000, help="HTTP port (0: any free port, printed)")
    serve.add_argument(
        "--max-sessions", type=positive_int, default=4, help="HTTP: simulators alive at once (default 4)"
    )
    serve.add_argument(
        "--max-client-slots",
        type=positive_int,
        help="HTTP with tokens: simulators one token's client runs at once (default: all but one of "
        "--max-sessions, so that no client holds them all while another asks)",
    )
    serve.add_argument(
        "--idle-timeout",
        type=positive_float,
        default=300.0,
        help="HTTP: end sessions without a tool call for this long, freeing their simulator (s, default 300)",
    )
    serve.add_argument(
        "--request-timeout",
        type=positive_float,
        default=15.0,
        help="HTTP: close a connection whose request (headers and body) has not arrived whole this long after "
        "its first byte (s, default 15)",
    )
    serve.add_argument("--allow-task-switch", action="store_true", help="let reset(task=...) switch tasks")
    serve.add_argument(
        "--step-timeout", type=positive_float, default=120.0, help="seconds before a simulator call is a hang"
    )
    serve.add_argument("--agent", default="unknown", help="who drives this session (written to meta.json)")
    serve.add_argument("--max-tries", type=positive_int, help="refuse resets after this many tries (default: no limit)")
    serve.add_argument(
        "--max-episode-steps",
        type=episode_limit,
        help="control steps per try (default: the benchmark's own limit; see docs/launcher.md for the paper's)",
    )
    add_condition_args(serve)
    add_view_args(serve)
    serve.add_argument("--session-dir", help="stdio: write the session's files into this folder (not under --out)")
    serve.add_argument(
        "--auth-token-file",
        help="HTTP: a file of bearer tokens clients must send, one a line (or set FAEA_AUTH_TOKEN)",
    )
    serve.add_argument(
        "--allowed-host", action="append", default=[], help="HTTP: also accept this Host header (repeatable)"
    )
    serve.add_argument(
        "--allowed-origin", action="append", default=[], help="HTTP: also accept this Origin (repeatable)"
    )


def add_server_commands(sub: argparse._SubParsersAction) -> None:
    serve = sub.add_parser("serve", help="serve one task's simulator over MCP")
    _add_serve_args(serve)
    serve.set_defaults(func=cmd_serve)

    tasks = sub.add_parser("tasks", help="list a benchmark's tasks")
    tasks.add_argument("--benchmark", required=True, help=f"one of: {', '.join(benchmark_names())}")
    tasks.add_argument("--json", action="store_true")
    tasks.set_defaults(func=cmd_tasks)

    rep = sub.add_parser(
        "replay", help="re-run an episode in a fresh simulator; exit 0 if it reproduces, 1 if not, 2 if invalid"
    )
    rep.add_argument(
        "episode", help="an episode.json, a run or session folder holding one, or an HDF5 file `faea export` wrote"
    )
    rep.add_argument(
        "--try",
        dest="try_index",
        type=positive_int,
        help="replay try N of a run or session folder (episodes/try-N.json: any try, a failed one too), and check "
        "that it ends in the same state",
    )
    rep.add_argument("--demo", help="HDF5: only this demo (default: every demo)")
    rep.add_argument("--video", help="also film the replay into this mp4")
    rep.add_argument("--camera", help="camera for --video (default: the first the adapter offers)")
    rep.set_defaults(func=cmd_replay)

    check = sub.add_parser("check", help="run the adapter conformance check")
    check.add_argument("--benchmark", help="only this benchmark (default: every installed one)")
    check.add_argument("--task", action="append", help="only these tasks (repeatable)")
    check.add_argument("--quiet", action="store_true", help="no progress bar")
    check.set_defaults(func=cmd_check)

    solve = sub.add_parser("solve", help="run the scripted agent on one task through `faea serve` over stdio")
    add_task_args(solve)
    solve.add_argument("--no-video", action="store_true")
    solve.add_argument("--max-tries", type=positive_int, help="tries the agent may play (default 3)")
    solve.add_argument(
        "--max-episode-steps", type=episode_limit, help="control steps per try (default: the benchmark's)"
    )
    add_view_args(solve)
    add_view_linger_arg(solve)
    solve.add_argument(
        "--tools", type=tool_tier, default="primitives", help="skills: serve the skill tier, and plan over it (LIBERO)"
    )
    solve.set_defaults(func=cmd_solve)
