"""`faea eval`: a policy (a Python callable, or a LeRobot policy) over tasks x seeds, written as a batch."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from faea.cli.agent_commands import check_out
from faea.cli.arguments import episode_limit, positive_int
from faea.cli.batch_commands import add_engine_args, add_selection_args, ray_engine, refuse_ray_only
from faea.cli.data_commands import image_size


def _manifest(args: argparse.Namespace, tasks: list, seeds: list[int], source: Any) -> dict[str, Any]:
    """batch.json: what the evaluation was asked to do (the report's denominator and header)."""
    from faea.launcher.evaluate import AGENT
    from faea.launcher.report import commit_of
    from faea.server.files import now

    return {
        "benchmark": args.benchmark,
        "tasks": [t.id for t in tasks],
        "seeds": seeds,
        "agent": AGENT,
        "model": source.name,
        "policy": source.name,
        "policy_kind": source.kind,
        "prompt": None,
        "limits": {"max_episode_steps": args.max_episode_steps},
        "started_at": now(),
        "commit": commit_of(Path(__file__).parent),
    }


def _engine(args: argparse.Namespace, source: Any) -> Any:
    from faea.launcher.batch import default_parallel
    from faea.launcher.evaluate import EvalEngine, rollout_on_node

    if args.engine == "local":
        refuse_ray_only(args)
        return EvalEngine(args.parallel or default_parallel(), source)
    return ray_engine(args, job=rollout_on_node)


def cmd_eval(args: argparse.Namespace) -> int:
    from faea.launcher.batch import Progress, run_batch, select_tasks
    from faea.launcher.evaluate import EvalRequest
    from faea.launcher.interrupts import STOPPING, run_interruptibly
    from faea.launcher.policies import load_policy
    from faea.launcher.report import MANIFEST, write_report
    from faea.server.files import write_json

    tasks = select_tasks(args.benchmark, args.tasks)
    seeds = args.seeds or [0]
    folder = args.out or f"runs/eval-{time.strftime('%Y%m%d-%H%M%S')}"
    source = load_policy(args.policy, log=Path(folder) / "policy.log")  # one that cannot load stops here
    out = check_out(folder)
    engine = _engine(args, source)  # before anything runs: --engine ray without Ray stops here
    write_json(out / MANIFEST, _manifest(args, tasks, seeds, source))
    template = EvalRequest(
        args.benchmark,
        tasks[0].id,
        0,
        policy=args.policy,
        max_episode_steps=args.max_episode_steps,
        video=args.video,
        cameras=tuple(args.cameras or ()),
        image_size=args.image_size,
    )

    async def evaluate() -> None:
        async with engine:
            print(
                f"faea: {source.name} on {len(tasks)} tasks x {len(seeds)} seeds, {engine.capacity} at a time "
                f"({engine.name} engine), into {out}",
                file=sys.stderr,
            )
            progress = Progress(len(tasks) * len(seeds))
            await run_batch(template, tasks, seeds, out, engine.capacity, progress, engine=engine)

    interrupted = False
    try:
        run_interruptibly(evaluate, notice=STOPPING)
    except KeyboardInterrupt:
        interrupted = True
    written = write_report(out)
    print(written["markdown"].read_text().split("## Runs that did not succeed")[0], end="")
    print(f"faea: report in {written['html']} and {written['markdown']}", file=sys.stderr)
    if interrupted:
        print(f"faea: interrupted; run the same command with --out {out} to resume", file=sys.stderr)
        return 130
    return 0


def add_eval_command(sub: argparse._SubParsersAction) -> None:
    from faea.launcher.batch import default_parallel

    evaluate = sub.add_parser(
        "eval", help="run a policy (module:function, or a LeRobot policy folder) over tasks x seeds, as a batch"
    )
    add_selection_args(evaluate)
    evaluate.add_argument(
        "--policy",
        required=True,
        help="module:function (faea/Sim-v0 observation -> action), or a LeRobot policy folder (docs/training.md)",
    )
    evaluate.add_argument("--out", help="the evaluation's folder (default runs/eval-<time>); the same again resumes")
    evaluate.add_argument(
        "--parallel", type=positive_int, help=f"rollouts at a time (default: local {default_parallel()}, cores/2)"
    )
    evaluate.add_argument(
        "--max-episode-steps", type=episode_limit, help="control steps per rollout (default: the benchmark's limit)"
    )
    evaluate.add_argument(
        "--no-video", dest="video", action="store_false", help="do not film the replay of each success (video.mp4)"
    )
    evaluate.add_argument(
        "--cameras",
        nargs="+",
        help="images in a callable's observation (a LeRobot policy's: the ones it was trained on)",
    )
    evaluate.add_argument("--image-size", type=image_size, help="128 or WIDTHxHEIGHT (default: the policy's, else 128)")
    add_engine_args(evaluate)
    evaluate.set_defaults(func=cmd_eval)
