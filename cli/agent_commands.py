"""`faea run`, `mcp-config`, `audit`, `debug`: the agent side of the command line (`batch`: `faea.cli.batch_commands`)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import anyio

from faea.adapters.registry import benchmark_names, check_task
from faea.agent_config import DEFAULT_MODEL, SERVER_NAME, AgentSettings, mcp_config, serve_args
from faea.cli.arguments import (
    add_condition_args,
    add_view_args,
    add_view_linger_arg,
    agent_choice,
    agent_grid,
    agent_names,
    episode_limit,
    non_negative_int,
    positive_float,
    positive_int,
    tool_tier,
    view_port_of,
)
from faea.contract.errors import FaeaError
from faea.prompts import VARIANTS


def settings_of(args: argparse.Namespace, perturb: object = None, tools: str | None = None) -> AgentSettings:
    """The run's settings; `perturb` and `tools` are one point of a batch's grid (run: args.perturb, args.tools)."""
    perturb = args.perturb if perturb is None else perturb
    tools = tools or (args.tools if isinstance(args.tools, str) else args.tools[0])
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
        tools=tools,
    )


def check_out(out: str) -> Path:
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
    from faea.launcher.run import (
        RunRequest,
        check_host,
        check_scripted,
        choose_agent,
        describe_error,
        fresh_folder,
        run_task,
        task_folder,
    )
    from faea.launcher.view_linger import lingering_view

    check_task(args.benchmark, args.task)
    agent = choose_agent(args.agent)[0]
    if agent == "scripted":
        check_scripted(args.benchmark, args.task)  # before any folder: a task without a skill makes nothing
    notice = lambda text: print(f"faea: {text}", file=sys.stderr)  # noqa: E731
    settings = settings_of(args)
    if unkept := check_host(agent, settings):  # a host that cannot reach a model says why, before any folder
        notice(unkept)
    # The scripted agent's server prints its own view: line; an agent host's server's stderr is not shown.
    view_port = view_port_of(args, fixed=True, announce=agent != "scripted")
    settings = dataclasses.replace(settings, view_port=view_port)
    request = RunRequest(args.benchmark, args.task, args.seed, args.prompt, settings, args.agent, args.failure_videos)
    folder = fresh_folder(task_folder(check_out(args.out), request))
    keeper = lingering_view(settings.view_port, folder, args.view_linger)  # the page outlives the run
    try:
        meta = anyio.run(lambda: run_task(request, folder, on_notice=notice))
    except KeyboardInterrupt:
        keeper.stop()
        print(f"faea: interrupted; what was written is in {folder}", file=sys.stderr)
        return 130
    except Exception as exc:
        why = str(exc) if isinstance(exc, FaeaError) else describe_error(exc)  # ours: the message says what to do
        print(f"faea: the run failed: {why}\nfaea: what was written is in {folder}", file=sys.stderr)
        return keeper.linger(1)
    print(
        json.dumps(
            {
                k: meta.get(k)
                for k in ("success", "agent", "stop_reason", "num_tries", "tool_calls", "cost_usd", "wall_s")
            }
        )
    )
    if meta.get("host_error"):  # the host's own words: not logged in, no key, no such model, ...
        print(f"faea: the task was not solved: {host_label(meta['agent'])} says: {meta['host_error']}", file=sys.stderr)
    elif not meta["success"]:
        print(f"faea: the task was not solved ({meta.get('stop_reason')})", file=sys.stderr)
    print(f"faea: results in {folder}", file=sys.stderr)
    return keeper.linger(0 if meta["success"] else 1)


def host_label(agent: str) -> str:
    from faea.launcher.hosts import HOSTS, get_host

    return get_host(agent).label if agent in HOSTS else agent


def cmd_mcp_config(args: argparse.Namespace) -> int:
    check_task(args.benchmark, args.task)
    if args.host != "claude":
        return _write_host_config(args)
    config = mcp_config(args.benchmark, args.task, **_serve_options(args))  # type: ignore[arg-type]
    if args.output:
        from faea.server.files import write_json

        write_json(Path(args.output), config)
        print(f"faea: wrote {args.output}; use: claude --mcp-config {args.output}", file=sys.stderr)
    else:
        print(json.dumps(config, indent=2))
    return 0


def _serve_options(args: argparse.Namespace) -> dict[str, object]:
    return {
        "seed": args.seed,
        "max_tries": args.max_tries,
        "out": Path(args.out).resolve() if args.out else None,
        "step_timeout": args.step_timeout,
        "allow_task_switch": args.allow_task_switch,
        "max_episode_steps": args.max_episode_steps,
        "view_port": view_port_of(args),
        **_settings_conditions(args),
    }


def _write_host_config(args: argparse.Namespace) -> int:
    """`faea mcp-config --host codex|gemini`: the host's own config; with -o, merged into that file."""
    from faea.agent_config.host_configs import merge_codex_config, merge_gemini_settings
    from faea.launcher.hosts import get_host
    from faea.server.files import write_text

    host = get_host(args.host)
    argv = serve_args(args.benchmark, args.task, agent=args.host, **_serve_options(args))  # type: ignore[arg-type]
    attach = host.attach_config(argv)
    if not args.output:
        print(attach.text, end="")
        print(f"faea: put this in {attach.usual_path} (or pass -o FILE); check with: {attach.check}", file=sys.stderr)
        return 0
    path = Path(args.output).expanduser()
    existing = path.read_text() if path.exists() else ""
    merge = merge_codex_config if args.host == "codex" else merge_gemini_settings
    try:
        text = merge(existing, argv)
    except ValueError as exc:
        raise FaeaError(f"cannot add the server to {path}: {exc}; fix the file or write another with -o") from None
    write_text(path, text)  # the user's own settings: never left half-written
    print(f"faea: wrote the server {SERVER_NAME!r} into {path}; check with: {attach.check}", file=sys.stderr)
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
        "tools": args.tools if args.tools != "primitives" else None,
    }


def cmd_debug(args: argparse.Namespace) -> int:
    import time

    from mcp.client.stdio import StdioServerParameters

    from faea.launcher.debug import repl

    check_task(args.benchmark, args.task)
    slug = args.task.replace("/", "_")
    session_dir = check_out(args.out) / f"debug-{args.benchmark}-{slug}-{time.strftime('%Y%m%d-%H%M%S')}"
    command, *rest = serve_args(
        args.benchmark,
        args.task,
        seed=args.seed,
        agent="human",
        session_dir=session_dir,
        allow_task_switch=True,
        view_port=view_port_of(args, fixed=True, announce=False),  # the server prints it on this terminal
        tools=args.tools if args.tools != "primitives" else None,
    )
    print(f"faea: this session's files go to {session_dir}", file=sys.stderr)
    from faea.adapters.registry import get_benchmark

    def task_ids() -> list[str]:
        return [t.id for t in get_benchmark(args.benchmark).tasks()]

    repl(StdioServerParameters(command=command, args=rest), session_dir, tasks=task_ids)
    return 0


def add_agent_args(p: argparse.ArgumentParser) -> None:
    """The options `faea run` and `faea batch` share: the agent, its limits, the output root."""
    p.add_argument("--prompt", choices=VARIANTS, default="baseline", help="prompt variant (default baseline)")
    p.add_argument(
        "--model",
        default=DEFAULT_MODEL,
        help="pin the host's model (default: the host CLI's own default; meta.json records the ones used)",
    )
    grid = p.prog.endswith("batch")
    p.add_argument(
        "--agent",
        type=agent_grid if grid else agent_choice,
        default=["auto"] if grid else "auto",
        help=f"{', '.join(agent_names())}, or auto: Claude when an Anthropic API key is configured, else the "
        "scripted agent (docs/hosts.md)" + (" ('/' between agents compares them: claude/codex/gemini)" if grid else ""),
    )
    p.add_argument("--max-turns", type=positive_int, default=200)
    p.add_argument("--max-tries", type=positive_int, help="resets allowed (the pilot prompt sets 10)")
    p.add_argument("--max-episode-steps", type=episode_limit, help="control steps per try (default: the benchmark's)")
    p.add_argument("--time-limit", type=positive_float, default=1800.0, help="seconds per task (default 1800)")
    p.add_argument("--max-budget", type=positive_float, default=10.0, help="USD per task (default 10)")
    p.add_argument("--coding-tools", action="store_true", help="also allow Bash/Read/Write/Edit (off by default)")
    p.add_argument(
        "--failure-videos",
        choices=["last", "all", "none"],
        default="last",
        help="a run that fails: film its last try, all its tries, or none, by replay after the run (default last)",
    )
    if p.prog.endswith("batch"):
        p.add_argument("--out", help="the batch's folder (default: a new runs/batch-<time>/); the same --out resumes")
    else:
        p.add_argument("--out", default="runs", help="output root (default runs/)")
    add_condition_args(p, grid=p.prog.endswith("batch"))


def add_agent_commands(sub: argparse._SubParsersAction) -> None:
    benchmarks = ", ".join(benchmark_names())

    run = sub.add_parser("run", help="run one agent session on one task")
    run.add_argument("--benchmark", required=True, help=f"one of: {benchmarks}")
    run.add_argument("--task", required=True)
    run.add_argument("--seed", type=non_negative_int, default=0)
    add_agent_args(run)
    add_view_args(run)
    add_view_linger_arg(run)
    run.set_defaults(func=cmd_run)

    config = sub.add_parser("mcp-config", help="write a host's MCP config (Claude, Codex, Gemini) for one task")
    config.add_argument(
        "--host",
        choices=["claude", "codex", "gemini"],
        default="claude",
        help="claude: .mcp.json (claude --mcp-config); codex: config.toml [mcp_servers.sim]; gemini: settings.json",
    )
    config.add_argument("--benchmark", required=True, help=f"one of: {benchmarks}")
    config.add_argument("--task", required=True)
    config.add_argument("--seed", type=non_negative_int, default=0)
    config.add_argument("--max-tries", type=positive_int)
    config.add_argument("--max-episode-steps", type=episode_limit)
    config.add_argument("--out", help="where the server writes its sessions (default: runs/ under the agent's cwd)")
    config.add_argument("--step-timeout", type=positive_float, help="seconds before a simulator call is a hang")
    config.add_argument("--allow-task-switch", action="store_true", help="let reset(task=...) switch tasks")
    add_condition_args(config)
    add_view_args(config)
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
    debug.add_argument(
        "--tools", type=tool_tier, default="primitives", help="skills: also the skill tools (the `skill` command)"
    )
    add_view_args(debug)
    debug.set_defaults(func=cmd_debug)
