"""The data loop's tables (`bench/training_loop.py --stage table`), from what its stages left on disk."""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path
from typing import Any

from faea.launcher.compare import wilson


def _rows(batch: Path) -> list[dict[str, str]]:
    path = batch / "report" / "runs.csv"
    if not path.exists():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def _rate(rows: list[dict[str, str]]) -> str:
    if not rows:
        return "–"
    solved = sum(r["status"] == "solved" for r in rows)
    low, high = wilson(solved, len(rows)) or (0.0, 0.0)
    return f"{solved}/{len(rows)} ({low:.0%}–{high:.0%})"


def _steps(rows: list[dict[str, str]]) -> str:
    metas = [json.loads((Path(r["folder"]) / "meta.json").read_text()) for r in rows if r["status"] == "solved"]
    steps = [m["steps"] for m in metas if m.get("steps")]
    return f"{statistics.median(steps):g}" if steps else "–"


def _training(out: Path) -> dict[tuple[str, int], dict[str, Any]]:
    path = out / "train.jsonl"
    lines = path.read_text().splitlines() if path.exists() else []
    return {(r["task"], r["demos"]): r for r in map(json.loads, lines)}


def success_table(out: Path, tasks: list[str], sizes: tuple[int, ...], seeds: list[int]) -> list[str]:
    trained = _training(out)
    head = ["task", "scripted agent", *(f"ACT, {k} demos" for k in sizes), "steps to success (scripted / ACT 50)"]
    head += [f"training s ({k})" for k in sizes]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    scripted = _rows(out / "scripted-test")
    totals: dict[str, list[dict[str, str]]] = {"scripted": []}
    for task in tasks:
        mine = [r for r in scripted if r["task"] == task]
        totals["scripted"] += mine
        cells = [task, _rate(mine)]
        for k in sizes:
            evaluated = _rows(out / "eval" / f"{task}-{k}")
            totals.setdefault(str(k), []).extend(evaluated)
            cells.append(_rate(evaluated))
        cells.append(f"{_steps(mine)} / {_steps(_rows(out / 'eval' / f'{task}-{sizes[-1]}'))}")
        cells += [str(trained.get((task, k), {}).get("seconds", "–")) for k in sizes]
        lines.append("| " + " | ".join(cells) + " |")
    cells = ["all", _rate(totals["scripted"]), *(_rate(totals.get(str(k), [])) for k in sizes), ""]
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
    head = [
        "policy",
        "--parallel",
        "rollouts",
        "wall s",
        "rollouts / min",
        "env steps / s",
        "raw MetaWorld steps / s",
        "ratio",
    ]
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
        "## The demonstrations (training seeds; quality of the 50-demonstration sets)",
        *demos_table(out, tasks),
        "## Evaluation throughput",
        *throughput_table(out),
    ]
    path = out / "loop.md"
    path.write_text("\n\n".join(_join_tables(parts)) + "\n")
    record = {"machine": machine, "tasks": tasks, "sizes": list(sizes), "test_seeds": seeds}
    (out / "loop.json").write_text(json.dumps(record, indent=1) + "\n")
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
