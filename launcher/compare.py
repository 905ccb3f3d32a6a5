"""`faea report A B ...`: batches side by side, in the layout of the FAEA paper's results tables.

One column per batch, labelled with what sets it apart (its agent host and version, model, prompt,
tool tier, observation and perturbation, from its ``batch.json`` and its runs' meta.json). First the
success rate per suite (category) with its 95 % Wilson interval, then the success per task, then, per
suite, what a solved task cost: tries, tool calls, turns, input and output tokens, USD (or "not
reported", for a host that reports none) and seconds per solved run.

Batches are compared on the runs they all planned (the same task and seed): where their task sets
or seeds differ, a warning says how (on the page too), and the runs only some planned are left out
unless ``all_runs`` (``faea report --all-runs``) compares each batch on everything it planned.
Written as ``comparison.md``, ``comparison.html``, ``comparison.csv`` (per suite) and
``comparison_tasks.csv`` (per task) under ``--out``.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from faea.contract.errors import FaeaError
from faea.launcher.report import MANIFEST, _read_json, collect_runs

Z95 = 1.959964
NOT_REPORTED = "not reported"
RunKey = tuple[str, str, int]  # (benchmark, task, seed)


def wilson(solved: int, runs: int) -> tuple[float, float] | None:
    """The 95 % Wilson score interval of a success rate (defined for any count, 0 and all included)."""
    if runs == 0:
        return None
    p = solved / runs
    centre = (p + Z95**2 / (2 * runs)) / (1 + Z95**2 / runs)
    half = Z95 * math.sqrt(p * (1 - p) / runs + Z95**2 / (4 * runs**2)) / (1 + Z95**2 / runs)
    return max(0.0, centre - half), min(1.0, centre + half)


class NothingInCommonError(FaeaError):
    """Batches that share no run: there is nothing to compare them on."""


@dataclass
class Column:
    """One batch: its label's parts and its runs (every run it planned, or the ones compared)."""

    folder: Path
    rows: list[dict[str, Any]]
    settings: dict[str, str]
    planned: list[RunKey] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.folder.name


def run_key(row: dict[str, Any]) -> RunKey:
    return (str(row["benchmark"]), str(row["task"]), int(row["seed"]))


def _seen(rows: list[dict[str, Any]], key: str) -> str:
    values = sorted({str(v) for r in rows for v in _values(r.get(key)) if v not in (None, "")})
    return ", ".join(values) or "–"


def _values(value: Any) -> list[Any]:
    return value if isinstance(value, list) else [value]


def load_column(folder: Path) -> Column:
    manifest = _read_json(folder / MANIFEST)
    rows = collect_runs(folder, manifest)
    metas = []
    for row in rows:
        meta = (_read_json(Path(row["folder"]) / "meta.json") or {}) if row["folder"] else {}
        wall = meta.get("wall_s")
        row["seconds"] = wall if isinstance(wall, int | float) and not isinstance(wall, bool) else None
        row["cost_reported"] = meta.get("cost_reported", meta.get("cost_usd") is not None)
        metas.append(meta)
    manifest = manifest or {}
    settings = {
        "agent": _seen(rows, "agent") if rows else str(manifest.get("agent", "–")),
        "host version": _seen(metas, "host_version"),
        "model": _seen(metas, "models_used") if any(m.get("models_used") for m in metas) else _seen(rows, "model"),
        "prompt": str(manifest.get("prompt") or _seen(rows, "prompt")),
        "tools": str(manifest.get("tools") or "primitives"),
        "observation": str(manifest.get("observation") or _seen(metas, "observation")).replace("–", "state"),
        "perturbation": str(manifest.get("perturbation") or "none"),
    }
    return Column(folder, rows, settings, [run_key(r) for r in rows])


def _listed(values: set[Any]) -> str:
    return ", ".join(map(str, sorted(values))) or "none"


def differences(columns: list[Column]) -> list[str]:
    """How the batches' plans differ (tasks, seeds, runs), one sentence a batch; none when they agree."""
    plans = [set(c.planned) for c in columns]
    if all(p == plans[0] for p in plans):
        return []
    tasks = [{(b, t) for b, t, _ in p} for p in plans]
    seeds = [{s for _, _, s in p} for p in plans]
    every_task, every_seed = set.intersection(*tasks), set.intersection(*seeds)
    said = []
    for column, plan, own_tasks, own_seeds in zip(columns, plans, tasks, seeds, strict=True):
        extra_tasks = {t for _, t in own_tasks - every_task}
        extra_seeds = own_seeds - every_seed
        parts = [f"{len(plan)} runs"]
        parts += [f"tasks the others lack: {_listed(extra_tasks)}"] if extra_tasks else []
        parts += [f"seeds the others lack: {_listed(extra_seeds)}"] if extra_seeds else []
        parts += ["each planned by the others too"] if not (extra_tasks or extra_seeds) else []
        said.append(f"{column.name}: " + "; ".join(parts))
    return said


def restrict(columns: list[Column]) -> list[Column]:
    """Each batch on the runs every batch planned."""
    common = set.intersection(*(set(c.planned) for c in columns))
    if not common:
        raise NothingInCommonError(
            "the batches share no run (no task and seed planned by all of them): compare them with --all-runs, "
            "each on its own runs, or give batches of the same tasks and seeds"
        )
    return [Column(c.folder, [r for r in c.rows if run_key(r) in common], c.settings, c.planned) for c in columns]


def _per_solved(rows: list[dict[str, Any]], key: str) -> float | None:
    values = [r[key] for r in rows if r["success"] and isinstance(r.get(key), int | float)]
    return statistics.mean(values) if values else None


def _rounded(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


COSTS = [  # (label, row key, digits)
    ("tries / solved", "tries", 2),
    ("tool calls / solved", "tool_calls", 1),
    ("turns / solved", "turns", 1),
    ("input tokens / solved", "input_tokens", 0),
    ("output tokens / solved", "output_tokens", 0),
    ("USD / solved", "cost_usd", 4),
    ("seconds / solved", "seconds", 1),
]


def _record(suite: str, column: Column, rows: list[dict[str, Any]]) -> dict[str, Any]:
    solved = sum(r["success"] for r in rows)
    interval = wilson(solved, len(rows))
    record: dict[str, Any] = {"suite": suite, "batch": column.name, **column.settings, "runs": len(rows)}
    record |= {"solved": solved, "success_rate": round(solved / len(rows), 3)}
    record |= {"ci95_low": round(interval[0], 3) if interval else None}
    record |= {"ci95_high": round(interval[1], 3) if interval else None}
    for _, key, digits in COSTS:
        record[f"{key}_per_solved"] = _rounded(_per_solved(rows, key), digits)
    solved_rows = [r for r in rows if r["success"]]
    record["cost_reported"] = any(r.get("cost_reported") for r in solved_rows) or not solved_rows
    return record


def suite_rows(columns: list[Column]) -> list[dict[str, Any]]:
    """One record per (suite, batch): the success rate and interval, and the costs per solved run."""
    suites = [*sorted({r["category"] for c in columns for r in c.rows}), "all"]
    records = []
    for suite in suites:
        for column in columns:
            rows = [r for r in column.rows if suite == "all" or r["category"] == suite]
            if rows:
                records.append(_record(suite, column, rows))
    return records


def task_rows(columns: list[Column]) -> list[dict[str, Any]]:
    """One record per (task, batch): runs, solved, and the mean tries to success of the solved ones."""
    tasks = sorted({(r["benchmark"], r["task"]) for c in columns for r in c.rows})
    records = []
    for benchmark, task in tasks:
        for column in columns:
            rows = [r for r in column.rows if (r["benchmark"], r["task"]) == (benchmark, task)]
            if not rows:
                continue
            tries = [r["tries_to_success"] for r in rows if isinstance(r.get("tries_to_success"), int | float)]
            records.append(
                {
                    "benchmark": benchmark,
                    "task": task,
                    "batch": column.name,
                    "runs": len(rows),
                    "solved": sum(r["success"] for r in rows),
                    "seeds": ", ".join(str(r["seed"]) for r in rows),
                    "tries_to_success_mean": round(statistics.mean(tries), 2) if tries else None,
                    "tool_calls_per_solved": _rounded(_per_solved(rows, "tool_calls"), 1),
                    "seconds_per_solved": _rounded(_per_solved(rows, "seconds"), 1),
                }
            )
    return records


@dataclass
class Comparison:
    columns: list[Column]
    suites: list[dict[str, Any]]
    tasks: list[dict[str, Any]]
    warnings: list[str]
    restricted: bool


def compare(batches: list[Path], all_runs: bool = False) -> Comparison:
    """The comparison of `batches`: on the runs they share, unless `all_runs`."""
    columns = [load_column(Path(b)) for b in batches]
    differ = differences(columns)
    restricted = bool(differ) and not all_runs
    if restricted:
        columns = restrict(columns)
    warnings = []
    if differ:
        shared = len(columns[0].rows) if restricted else None
        then = (
            f"compared on the {shared} runs they all planned (--all-runs: each on its own)"
            if restricted
            else "each compared on its own runs (--all-runs): the rates are over different tasks or seeds"
        )
        warnings.append(f"The batches differ in their tasks or seeds ({'; '.join(differ)}): {then}.")
    return Comparison(columns, suite_rows(columns), task_rows(columns), warnings, restricted)
