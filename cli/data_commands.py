"""`faea export` and `faea report`: what runs leave behind, as training data and as a page to read."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import anyio

from faea.cli.arguments import fail, positive_float, positive_int


def image_size(text: str) -> tuple[int, int]:
    """``128`` or ``160x120`` (width x height), each 16..1024 pixels."""
    parts = text.lower().split("x")
    try:
        width, height = (int(parts[0]), int(parts[0])) if len(parts) == 1 else (int(parts[0]), int(parts[1]))
    except (ValueError, IndexError):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not an image size: give 128 or WIDTHxHEIGHT, e.g. 160x120"
        ) from None
    if len(parts) > 2 or not (16 <= width <= 1024 and 16 <= height <= 1024):
        raise argparse.ArgumentTypeError(f"{text!r}: each side must be 16..1024 pixels")
    return width, height


class _Bar:
    """A tqdm bar over the episodes, with elapsed time and ETA, made when the total is known."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        from tqdm import tqdm

        if not total:
            return

        if self.bar is None:
            self.bar = tqdm(total=total, desc=self.label, unit="episode", file=sys.stderr, dynamic_ncols=True)
        self.bar.update(done - self.bar.n)
        if done == total:
            self.bar.close()


def cmd_export(args: argparse.Namespace) -> int:
    from faea.export import ExportOptions, export_runs

    options = ExportOptions(
        format=args.format,
        out=Path(args.out),
        cameras=tuple(args.cameras) if args.cameras else None,
        size=args.image_size,
        fps=args.fps,
        **({"parallel": args.parallel} if args.parallel else {}),
        quality=args.render,
        include_failures=args.include_failures,
        layout=args.layout,
    )
    record = anyio.run(
        lambda: export_runs([Path(p) for p in args.runs], options, progress=_Bar(f"export {args.format}"))
    )
    for refused in record["refused"]:
        print(f"faea: refused {refused['run']}: {refused['reason']}", file=sys.stderr)
    shown = {
        k: record[k] for k in ("format", "runs", "episodes_exported", "control_steps_exported", "datasets", "seconds")
    }
    print(json.dumps({**shown, "refused": len(record["refused"])}))
    failed = record["failed_tries_exported"]
    exported = f"{record['episodes_exported'] - failed} of {record['runs']} runs exported"
    if options.include_failures:
        exported += f", and {failed} failed tries (flagged: outcome)"
    print(f"faea: {exported}; record in {options.out / 'export.json'}", file=sys.stderr)
    return 0 if record["episodes_exported"] else 1


def cmd_data(args: argparse.Namespace) -> int:
    from faea.export.measure import measure_runs

    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    # What the simulators print goes to data.log (or nowhere), not over the progress bar.
    with open(out / "data.log" if out else os.devnull, "ab") as log:
        report, refused = anyio.run(
            lambda: measure_runs([Path(p) for p in args.runs], args.parallel, log, progress=_Bar("data"))
        )
    for item in refused:
        print(f"faea: left out {item['run']}: {item['reason']}", file=sys.stderr)
    if not report.episodes:
        return fail("no episode to measure: no run under these folders is a successful, replay-verified one")
    print(report.markdown(), end="")
    if out is not None:
        written = report.write(out)
        print(f"faea: {written['markdown']} and {written['json']}", file=sys.stderr)
    return 0


def _not_a_batch(folder: Path) -> str | None:
    from faea.launcher.report import MANIFEST, run_folders

    if not folder.is_dir():
        return f"{folder} is not a folder; give the --out folder of a `faea batch`"
    if not (folder / MANIFEST).exists() and not run_folders(folder):
        what = "a session or run folder" if (folder / "meta.json").exists() else "not a batch folder"
        return (
            f"{folder} is {what}: it holds no {MANIFEST} and no BENCHMARK/TASK/seed-N run folders. `faea report` "
            "reads a batch (the --out of `faea batch`); for one run, `faea replay` and `faea audit` read it"
        )
    return None


def cmd_report(args: argparse.Namespace) -> int:
    from faea.launcher.report import write_report

    folders = [Path(b) for b in args.batches]
    for folder in folders:
        problem = _not_a_batch(folder)
        if problem:
            return fail(problem)
    if len(folders) > 1:
        from faea.launcher.compare_page import write_comparison

        out = Path(args.out or f"runs/comparison-{time.strftime('%Y%m%d-%H%M%S')}")
        compared = write_comparison(folders, out, all_runs=args.all_runs)
        print(compared["markdown"].read_text(), end="")
        print(
            f"faea: comparison in {compared['html']} (open it in a browser), {compared['markdown']}, {compared['csv']}",
            file=sys.stderr,
        )
        return 0
    folder = folders[0]
    written = write_report(folder)
    print(written["markdown"].read_text(), end="")
    print(
        f"faea: report in {written['html']} (open it in a browser), {written['markdown']}, {written['runs_csv']}",
        file=sys.stderr,
    )
    return 0


def add_data_commands(sub: argparse._SubParsersAction) -> None:
    _add_export_command(sub)
    _add_data_and_report_commands(sub)


def _add_export_command(sub: argparse._SubParsersAction) -> None:
    export = sub.add_parser(
        "export", help="turn successful, replay-verified runs into a dataset (LeRobot v3, robomimic HDF5, ManiSkill)"
    )
    export.add_argument("runs", nargs="+", metavar="RUN_OR_BATCH", help="run folders or batch folders")
    export.add_argument("--format", required=True, choices=["lerobot", "hdf5", "maniskill"])
    export.add_argument(
        "--out", required=True, help="folder for the datasets (new datasets only: nothing is overwritten)"
    )
    export.add_argument(
        "--layout",
        choices=["default", "gym"],
        default="default",
        help="LeRobot only. default: LIBERO's community layout, faea's general one elsewhere; gym: what faea/Sim-v0 "
        "observes and the action it takes, one dataset per task, for policies that `faea eval` runs (docs/training.md)",
    )
    export.add_argument(
        "--cameras",
        nargs="+",
        help="cameras to record (default: a scene camera and the wrist camera; none in the gym layout)",
    )
    export.add_argument(
        "--image-size",
        type=image_size,
        help="128 or WIDTHxHEIGHT (default: the layout's own: 256 for LIBERO in LeRobot's community layout, else 128)",
    )
    export.add_argument(
        "--render",
        choices=["benchmark", "interactive"],
        help="benchmark: lit, shadowed and antialiased as the benchmark renders (the default); interactive: faster, "
        "same scene, what faea/Sim-v0 renders (the gym layout's default)",
    )
    export.add_argument("--fps", type=positive_float, help="LeRobot frames per second (default: the control rate)")
    export.add_argument(
        "--include-failures",
        action="store_true",
        help="also export every failed try (its episode re-run to the state it ended in), flagged with its outcome",
    )
    export.add_argument(
        "--parallel",
        type=positive_int,
        help="episodes re-run at a time, one simulator each (default: one per core, at most 4)",
    )
    export.set_defaults(func=cmd_export)


def _add_data_and_report_commands(sub: argparse._SubParsersAction) -> None:
    data = sub.add_parser(
        "data",
        help="what runs would give as training data: episode lengths, smoothness, spread of starts and trajectories",
    )
    data.add_argument("runs", nargs="+", metavar="RUN_OR_BATCH", help="run folders or batch folders")
    data.add_argument("--out", help="also write quality.md and quality.json here")
    data.add_argument(
        "--parallel", type=positive_int, help="episodes re-run at a time (default: one per core, at most 4)"
    )
    data.set_defaults(func=cmd_data)

    report = sub.add_parser(
        "report",
        help="a batch's results (per-run CSV, per-category summary, plots, an HTML page), or several batches compared",
    )
    report.add_argument(
        "batches", nargs="+", metavar="BATCH", help="the --out folder of a `faea batch` (several: compared)"
    )
    report.add_argument("--out", help="several batches: where the comparison goes (default runs/comparison-<time>)")
    report.add_argument(
        "--all-runs",
        action="store_true",
        help="several batches: each on every run it planned (default: on the task x seed runs all of them planned)",
    )
    report.set_defaults(func=cmd_report)
