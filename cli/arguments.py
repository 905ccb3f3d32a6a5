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
    from faea.server.episode import MAX_EPISODE_STEPS

    value = positive_int(text)
    if value > MAX_EPISODE_STEPS:
        raise argparse.ArgumentTypeError(f"{value} is more than faea allows ({MAX_EPISODE_STEPS} control steps a try)")
    return value


def add_task_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--benchmark", required=True, help=f"one of: {', '.join(benchmark_names())}")
    parser.add_argument("--task", required=True, help="task id (see `faea tasks --benchmark B`)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="episode seed / init-state index (default 0)")
    parser.add_argument("--out", default="runs", help="root folder for session outputs (default runs/)")
