"""The data loop's tables (`bench/training_loop.py --stage table`), from what its stages left on disk."""

from __future__ import annotations

import csv
import json
import re
import statistics
from pathlib import Path
from typing import Any

from faea.launcher.compare import wilson
from faea.server.files import write_json


def _rows(batch: Path) -> list[dict[str, str]]:
    path = batch / "report" / "runs.csv"
    if not path.exists():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def _rate(rows: list[dict[str, str]], first_try: bool = False) -> str:
    """Solved of all, with the 95 % Wilson interval; `first_try`: solved at the first try only."""
    if not rows:
        return "–"
    solved = sum(r["status"] == "solved" and (not first_try or r["tries_to_success"] == "1") for r in rows)
    low, high = wilson(solved, len(rows)) or (0.0, 0.0)
    return f"{solved}/{len(rows)} ({low:.0%}–{high:.0%})"


def _steps(rows: list[dict[str, str]]) -> str:
    """The median control steps to success of the solved runs (the report's ``steps``)."""
    steps = [float(r["steps"]) for r in rows if r["status"] == "solved" and r.get("steps")]
    return f"{statistics.median(steps):g}" if steps else "–"


def _training(out: Path) -> dict[tuple[str, int], dict[str, Any]]:
    path = out / "train.jsonl"
    lines = path.read_text().splitlines() if path.exists() else []
    return {(r["task"], r["demos"]): r for r in map(json.loads, lines)}


def step_split(out: Path, name: str) -> tuple[float, float] | None:
    """A training's seconds per step in its last logged window: (the update, the data loading)."""
    path = out / "logs" / f"train-{name}.log"
    found = re.findall(r"updt_s:([0-9.]+) data_s:([0-9.]+)", path.read_text(errors="replace")) if path.exists() else []
    return (float(found[-1][0]), float(found[-1][1])) if found else None


def training_table(out: Path, tasks: list[str], sizes: tuple[int, ...]) -> list[str]:
    trained = _training(out)
    head = [
        "task",
        "demos",
        "frames",
        "steps",
        "wall s (start-up included)",
        "s / step: update",
        "s / step: data loading",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for task in tasks:
        for k in sizes:
            record = trained.get((task, k))
            if record is None:
                continue
            split = step_split(out, f"{task}-{k}") or ("–", "–")
            cells = [task, k, record["frames"], record["steps"], record["seconds"], *split]
            lines.append("| " + " | ".join(map(str, cells)) + " |")
    return lines


def success_table(out: Path, tasks: list[str], sizes: tuple[int, ...], seeds: list[int]) -> list[str]:
    trained = _training(out)
    head = ["task", "scripted agent", "its first try", *(f"ACT, {k} demos" for k in sizes)]
    head += ["steps to success (scripted / ACT 50)"]
    head += [f"training s ({k})" for k in sizes]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    scripted = _rows(out / "scripted-test")
    totals: dict[str, list[dict[str, str]]] = {"scripted": []}
    for task in tasks:
        mine = [r for r in scripted if r["task"] == task]
        totals["scripted"] += mine
        cells = [task, _rate(mine), _rate(mine, first_try=True)]
        for k in sizes:
            evaluated = _rows(out / "eval" / f"{task}-{k}")
            totals.setdefault(str(k), []).extend(evaluated)
            cells.append(_rate(evaluated))
        cells.append(f"{_steps(mine)} / {_steps(_rows(out / 'eval' / f'{task}-{sizes[-1]}'))}")
        cells += [str(trained.get((task, k), {}).get("seconds", "–")) for k in sizes]
        lines.append("| " + " | ".join(cells) + " |")
    cells = ["all", _rate(totals["scripted"]), _rate(totals["scripted"], first_try=True)]
    cells += [*(_rate(totals.get(str(k), [])) for k in sizes), ""]
    cells += [str(round(sum(trained.get((t, k), {}).get("seconds", 0) for t in tasks))) for k in sizes]
    lines.append("| " + " | ".join(cells) + " |")
    return lines


def _quality_cells(quality: dict[str, Any]) -> list[str]:
    if not quality:
        return ["–"] * 6
    q = quality
    return [
        f"{q['steps_median']:g} ({q['steps_min']}–{q['steps_max']})",
        str(q["jerk_rms_median"]),
        f"{q['action_step_mean_mm']} / {q['action_step_max_mm']}",
        str(q["start_spread_m"]),
        str(q["trajectory_spread_m"]),
        str(q["nearest_trajectory_m"]),
    ]


def demos_table(out: Path, tasks: list[str]) -> list[str]:
    head = [
        "task",
        "training runs solved",
        "steps (median, min–max)",
        "hand jerk RMS m/s³",
        "target step mm (mean / max)",
    ]
    head += ["start spread m", "trajectory spread m", "nearest other trajectory m"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    demos = _rows(out / "demos")
    for task in tasks:
        mine = [r for r in demos if r["task"] == task]
        path = out / "quality" / task / "quality.json"
        quality = json.loads(path.read_text())["tasks"][0] if path.exists() else {}
        cells = [task, f"{sum(r['status'] == 'solved' for r in mine)}/{len(mine)}", *_quality_cells(quality)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def throughput_table(out: Path) -> list[str]:
    path = out / "throughput.json"
    if not path.exists():
        return ["(not measured)"]
    record = json.loads(path.read_text())
    head = ["policy", "--parallel", "rollouts (solved)", "wall s (start-up included)", "rollouts / min"]
    head += ["env steps / s", "steps / s within a rollout", "raw MetaWorld steps / s", "ratio to raw"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in record["runs"]:
        cells = [r["policy"], r["parallel"], f"{r['rollouts']} ({r['solved']})", r["seconds"], r["rollouts_per_minute"]]
        cells += [r["env_steps_per_second"], r["steps_per_second_in_a_rollout"], r["raw_steps_per_second"]]
        cells.append(r["ratio_to_raw"])
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    lines.append(
        f"\nRaw MetaWorld before and after: {record['raw_steps_per_second']} steps/s; load average {record['load_average']}."
    )
    return lines


def write_tables(out: Path, tasks: list[str], sizes: tuple[int, ...], seeds: list[int]) -> Path:
    machine = json.loads((out / "machine.json").read_text())
    parts = [
        "# The data loop",
        f"Machine: {machine['cpu']}, {machine['cores']} cores, {machine['memory_gb']} GB, no GPU; load average at the "
        f"start {machine['load_average']} (shared with other sessions); started {machine['started']}.",
        f"## Success on held-out seeds {seeds[0]}–{seeds[-1]} ({len(seeds)} per task; 95 % Wilson intervals)",
        *success_table(out, tasks, sizes, seeds),
        "## Training (LeRobot's `lerobot-train`, ACT, CPU, one thread)",
        *training_table(out, tasks, sizes),
        "## The demonstrations (training seeds; quality of the 50-demonstration sets)",
        *demos_table(out, tasks),
        "## Evaluation throughput",
        *throughput_table(out),
    ]
    path = out / "loop.md"
    path.write_text("\n\n".join(_join_tables(parts)) + "\n")
    record = {"machine": machine, "tasks": tasks, "sizes": list(sizes), "test_seeds": seeds}
    write_json(out / "loop.json", record, indent=1)
    return path


def _join_tables(parts: list[str]) -> list[str]:
    """Consecutive table lines joined into one block (the rest are paragraphs)."""
    blocks: list[str] = []
    for part in parts:
        if part.startswith("|") and blocks and blocks[-1].startswith("|"):
            blocks[-1] += "\n" + part
        else:
            blocks.append(part)
    return blocks
