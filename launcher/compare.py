"""`faea report A B ...`: batches side by side, in the layout of the FAEA paper's results tables.

One column per batch, labelled with what sets it apart (its agent, model, prompt, tool tier,
observation and perturbation, from its ``batch.json`` and its runs' meta.json). First the success rate
per suite (category) with its 95 % Wilson interval over the runs the batch planned; then, per suite,
what a solved task cost: tool calls, turns, tokens, USD and minutes per solved run. Written as
``comparison.md``, ``comparison.html`` and ``comparison.csv`` under ``--out``.
"""

from __future__ import annotations

import html
import math
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from faea.launcher.report import MANIFEST, _read_json, collect_runs, to_csv
from faea.launcher.report_page import STYLE, _md

Z95 = 1.959964


def wilson(solved: int, runs: int) -> tuple[float, float] | None:
    """The 95 % Wilson score interval of a success rate (defined for any count, 0 and all included)."""
    if runs == 0:
        return None
    p = solved / runs
    centre = (p + Z95**2 / (2 * runs)) / (1 + Z95**2 / runs)
    half = Z95 * math.sqrt(p * (1 - p) / runs + Z95**2 / (4 * runs**2)) / (1 + Z95**2 / runs)
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass
class Column:
    """One batch: its label's parts and its runs."""

    folder: Path
    rows: list[dict[str, Any]]
    settings: dict[str, str]

    @property
    def name(self) -> str:
        return self.folder.name


def _seen(rows: list[dict[str, Any]], key: str) -> str:
    values = sorted({str(r[key]) for r in rows if r.get(key) not in (None, "")})
    return ", ".join(values) or "–"


def load_column(folder: Path) -> Column:
    manifest = _read_json(folder / MANIFEST)
    rows = collect_runs(folder, manifest)
    metas = [_read_json(Path(r["folder"]) / "meta.json") or {} for r in rows if r["folder"]]
    manifest = manifest or {}
    settings = {
        "agent": _seen(rows, "agent") if rows else str(manifest.get("agent", "–")),
        "model": _seen(rows, "model"),
        "prompt": str(manifest.get("prompt") or _seen(rows, "prompt")),
        "tools": str(manifest.get("tools") or "primitives"),
        "observation": str(manifest.get("observation") or _seen(metas, "observation")).replace("–", "state"),
        "perturbation": str(manifest.get("perturbation") or "none"),
    }
    return Column(folder, rows, settings)


def _per_solved(rows: list[dict[str, Any]], key: str) -> float | None:
    values = [r[key] for r in rows if r["success"] and isinstance(r.get(key), int | float)]
    return statistics.mean(values) if values else None


def _tokens(row: dict[str, Any]) -> float | None:
    parts = [row.get("input_tokens"), row.get("output_tokens")]
    return (
        sum(p for p in parts if isinstance(p, int | float)) if any(isinstance(p, int | float) for p in parts) else None
    )


def suite_rows(columns: list[Column]) -> list[dict[str, Any]]:
    """One record per (suite, batch): the success rate and interval, and the costs per solved run."""
    suites = [*sorted({r["category"] for c in columns for r in c.rows}), "all"]
    records = []
    for suite in suites:
        for column in columns:
            rows = [r for r in column.rows if suite == "all" or r["category"] == suite]
            if not rows:
                continue
            solved = sum(r["success"] for r in rows)
            interval = wilson(solved, len(rows))
            with_tokens = [{**r, "tokens": _tokens(r)} for r in rows]
            records.append(
                {
                    "suite": suite,
                    "batch": column.name,
                    **column.settings,
                    "runs": len(rows),
                    "solved": solved,
                    "success_rate": round(solved / len(rows), 3),
                    "ci95_low": round(interval[0], 3) if interval else None,
                    "ci95_high": round(interval[1], 3) if interval else None,
                    "tool_calls_per_solved": _rounded(_per_solved(rows, "tool_calls"), 1),
                    "turns_per_solved": _rounded(_per_solved(rows, "turns"), 1),
                    "tokens_per_solved": _rounded(_per_solved(with_tokens, "tokens"), 0),
                    "cost_usd_per_solved": _rounded(_per_solved(rows, "cost_usd"), 4),
                    "minutes_per_solved": _rounded(_per_solved(rows, "minutes"), 2),
                }
            )
    return records


def _rounded(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


COST_ROWS = [
    ("tool calls / solved", "tool_calls_per_solved"),
    ("turns / solved", "turns_per_solved"),
    ("tokens / solved", "tokens_per_solved"),
    ("USD / solved", "cost_usd_per_solved"),
    ("minutes / solved", "minutes_per_solved"),
]
SETTING_ROWS = ["agent", "model", "prompt", "tools", "observation", "perturbation"]


def _success_cell(record: dict[str, Any] | None) -> str:
    if record is None:
        return "–"
    return (
        f"{100 * record['success_rate']:.1f} % [{100 * record['ci95_low']:.0f}–{100 * record['ci95_high']:.0f}] "
        f"({record['solved']}/{record['runs']})"
    )


def _value(value: Any) -> str:
    return "–" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


def tables(columns: list[Column], records: list[dict[str, Any]]) -> list[tuple[str, list[str], list[list[str]]]]:
    """(title, header, rows) of every table: the settings, success by suite, then each suite's costs."""
    at = {(r["suite"], r["batch"]): r for r in records}
    names = [c.name for c in columns]
    suites = list(dict.fromkeys(r["suite"] for r in records))
    made = [("Batches", ["", *names], [[key, *(c.settings[key] for c in columns)] for key in SETTING_ROWS])]
    success = [[suite, *(_success_cell(at.get((suite, n))) for n in names)] for suite in suites]
    made.append(("Success rate by suite (95 % Wilson interval, solved/runs)", ["suite", *names], success))
    for suite in suites:
        rows = [[label, *(_value(at.get((suite, n), {}).get(key)) for n in names)] for label, key in COST_ROWS]
        made.append((f"{suite}: per solved run", ["", *names], rows))
    return made


def write_comparison(batches: list[Path], out: Path) -> dict[str, Path]:
    columns = [load_column(Path(b)) for b in batches]
    records = suite_rows(columns)
    out.mkdir(parents=True, exist_ok=True)
    made = tables(columns, records)
    md = ["# faea: batches compared", ""]
    for title, header, rows in made:
        md += [f"## {_md(title)}", "", "| " + " | ".join(map(_md, header)) + " |", "|" + "---|" * len(header)]
        md += ["| " + " | ".join(map(_md, row)) + " |" for row in rows] + [""]
    (out / "comparison.md").write_text("\n".join(md))
    body = ""
    for title, header, rows in made:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        cells = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows)
        body += f"<h2>{html.escape(title)}</h2><table><thead><tr>{head}</tr></thead><tbody>{cells}</tbody></table>"
    page = (
        '<!doctype html><html lang="en"><head><meta charset="utf-8"><title>faea: batches compared</title>'
        f"<style>{STYLE}</style></head><body><h1>faea: batches compared</h1>{body}</body></html>\n"
    )
    (out / "comparison.html").write_text(page)
    columns_csv = ["suite", "batch", *SETTING_ROWS, "runs", "solved", "success_rate", "ci95_low", "ci95_high"]
    columns_csv += [key for _, key in COST_ROWS]
    (out / "comparison.csv").write_text(to_csv(records, columns_csv))
    return {"markdown": out / "comparison.md", "html": out / "comparison.html", "csv": out / "comparison.csv"}
