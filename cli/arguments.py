"""Argument types and helpers shared by the `faea` subcommands: numbers are checked before anything starts."""

from __future__ import annotations

import argparse
import math
import sys

from faea.adapters.registry import benchmark_names


def fail(message: str, code: int = 2) -> int:
    print(f"faea: {message}", file=sys.stderr)
    return code


def _number(text: str, kind: type, what: str) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
    return value


def positive_int(text: str) -> int:
    value = int(_number(text, int, "a whole number"))
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not allowed: give a whole number of at least 1")
    return value


def non_negative_int(text: str) -> int:
    value = int(_number(text, int, "a whole number"))
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is not allowed: give a whole number of at least 0")
    return value


def positive_float(text: str) -> float:
    value = _number(text, float, "a number")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value:g} is not allowed: give a number greater than 0")
    return value


def non_negative_float(text: str) -> float:
    value = _number(text, float, "a number")
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value:g} is not allowed: give a number of at least 0")
    return value


def port(text: str) -> int:
    value = int(_number(text, int, "a port number"))
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value} is not a port: give 1..65535, or 0 for any free port")
    return value


def episode_limit(text: str) -> int:
    from faea.server.session.episode import MAX_EPISODE_STEPS

    value = positive_int(text)
    if value > MAX_EPISODE_STEPS:
        raise argparse.ArgumentTypeError(f"{value} is more than faea allows ({MAX_EPISODE_STEPS} control steps a try)")
    return value


def perturbation(text: str) -> object:
    from faea.server.session.perturb import PerturbationError, parse_perturbation

    try:
        return parse_perturbation(text)
    except PerturbationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def perturbation_grid(text: str) -> object:
    from faea.server.session.perturb import PerturbationError, parse_grid

    try:
        return parse_grid(text)
    except PerturbationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def safety_limits(text: str) -> object:
    from faea.adapters.safety import SafetyLimitError, parse_limits

    try:
        return parse_limits(text)
    except SafetyLimitError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


TIERS = ("primitives", "skills")  # `--tools`: which tools the server registers (`faea.server.mcp.skill_tools`)


def tool_tier(text: str) -> str:
    if "/" in text:
        raise argparse.ArgumentTypeError(f"{text!r}: a grid of tiers ('/' between them) is for faea batch")
    if text not in TIERS:
        raise argparse.ArgumentTypeError(f"unknown tool tier {text!r}; valid: {', '.join(TIERS)}")
    return text


def tool_tiers(text: str) -> list[str]:
    tiers = [tool_tier(t) for t in text.split("/")]
    if len(set(tiers)) != len(tiers):
        raise argparse.ArgumentTypeError(f"a tier is named twice in {text!r}")
    return tiers


def agent_names() -> list[str]:
    from faea.launcher.hosts import agent_names as registered

    return registered()


def agent_choice(text: str) -> str:
    """`--agent`: a host, the scripted agent, or auto."""
    if "/" in text:
        raise argparse.ArgumentTypeError(f"{text!r}: a grid of agents ('/' between them) is for faea batch")
    if text not in ("auto", *agent_names()):
        raise argparse.ArgumentTypeError(f"unknown agent {text!r}; valid: auto, {', '.join(agent_names())}")
    return text


def agent_grid(text: str) -> list[str]:
    """`faea batch --agent claude/codex/gemini`: several agents, each a batch of its own, compared."""
    agents = [agent_choice(a) for a in text.split("/")]
    if len(set(agents)) != len(agents):
        raise argparse.ArgumentTypeError(f"an agent is named twice in {text!r}")
    if len(agents) > 1 and "auto" in agents:
        raise argparse.ArgumentTypeError("name the agents of a grid: auto picks one by the environment")
    return agents


def add_condition_args(parser: argparse.ArgumentParser, grid: bool = False) -> None:
    """--perturb, --observation, --tools, --safety (docs/robustness.md); `grid`: --perturb and --tools
    may span a grid."""
    from faea.server.observation import MODES
    from faea.server.session.perturb import PROFILES

    sweep = " ('/' between values sweeps a grid: noise=0/0.01/0.02)" if grid else ""
    parser.add_argument(
        "--perturb",
        type=perturbation_grid if grid else perturbation,
        help=f"perturb the observed object poses: a profile ({', '.join(PROFILES)}) and/or "
        f"noise=M,rot=DEG,yaw=DEG,bias=M,latency=STEPS,drop=P,seed=N{sweep}",
    )
    parser.add_argument(
        "--observation",
        choices=MODES,
        default="state",
        help="state: privileged poses (default); vision: proprioception + camera RGB, depth and matrices",
    )
    parser.add_argument(
        "--tools",
        type=tool_tiers if grid else tool_tier,
        default=["primitives"] if grid else "primitives",
        help="primitives: the five tools, the paper's setting (default); skills: also pick, place, push, open, "
        "close, turn_on, turn_off" + (" ('/' between tiers compares them: primitives/skills)" if grid else ""),
    )
    parser.add_argument(
        "--safety",
        type=safety_limits,
        help="a safety supervisor: 'on' (default limits) and/or speed=M/S,force=N,collision=N",
    )


def add_task_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--benchmark", required=True, help=f"one of: {', '.join(benchmark_names())}")
    parser.add_argument("--task", required=True, help="task id (see `faea tasks --benchmark B`)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="episode seed / init-state index (default 0)")
    parser.add_argument("--out", default="runs", help="root folder for session outputs (default runs/)")


def add_view_args(parser: argparse.ArgumentParser) -> None:
    """`--view` and `--view-port`: a live web view of the session (docs/view.md)."""
    parser.add_argument(
        "--view", action="store_true", help="serve a live web view to watch and steer the session (prints view: URL)"
    )
    parser.add_argument(
        "--view-port", type=port, help="the view's loopback port (default: any free one); implies --view"
    )


def add_view_linger_arg(parser: argparse.ArgumentParser) -> None:
    """`--view-linger`: how long the page outlives a `faea run` or `faea solve` (docs/view.md)."""
    parser.add_argument(
        "--view-linger",
        type=non_negative_float,
        metavar="SECONDS",
        help="keep the view's page up this long after the run (0: not at all; default with --view: until Ctrl-C); "
        "implies --view",
    )


def view_port_of(args: argparse.Namespace, fixed: bool = False, announce: bool = False) -> int | None:
    """The view's port the options ask for (0: any), None for no view; `fixed`: a free port chosen now, for
    a server another program starts; `announce`: that program does not show the server's stderr, so its
    ``view:`` login link is printed here once the server serves it."""
    wanted = args.view_port if args.view_port is not None else (0 if args.view else None)
    if wanted is None and getattr(args, "view_linger", None) is not None:
        wanted = 0
    if wanted == 0 and fixed:
        import socket

        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            wanted = probe.getsockname()[1]
    if fixed and announce and wanted is not None:
        from faea.server.live.access import announce_when_published

        announce_when_published(f"http://127.0.0.1:{wanted}/")
    return wanted
