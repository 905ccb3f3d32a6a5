"""The comparison of batches as people read it: Markdown, an HTML page and CSV (`faea.launcher.compare`)."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

from faea.launcher.compare import COSTS, NOT_REPORTED, Comparison, compare
from faea.launcher.report import to_csv
from faea.launcher.report_page import STYLE, _md

SETTING_ROWS = ["agent", "host version", "model", "prompt", "tools", "observation", "perturbation"]
TITLE = "faea: batches compared"
WARNING_STYLE = ".warning { background: #fff6e0; border: 1px solid #e0b040; padding: .5em 1em; }"
Table = tuple[str, list[str], list[list[str]]]


def _success_cell(record: dict[str, Any] | None) -> str:
    if record is None:
        return "–"
    return (
        f"{100 * record['success_rate']:.1f} % [{100 * record['ci95_low']:.0f}–{100 * record['ci95_high']:.0f}] "
        f"({record['solved']}/{record['runs']})"
    )


def _value(value: Any) -> str:
    return "–" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


def _cost_cell(record: dict[str, Any] | None, key: str) -> str:
    if record is None:
        return "–"
    if key == "cost_usd" and not record["cost_reported"]:
        return NOT_REPORTED  # the host reports tokens only
    return _value(record.get(f"{key}_per_solved"))


def _task_cell(record: dict[str, Any] | None) -> str:
    if record is None:
        return "–"
    tries = record["tries_to_success_mean"]
    said = f" ({tries:g} {'try' if tries == 1 else 'tries'})" if tries is not None else ""
    return f"{record['solved']}/{record['runs']}{said}"


def tables(comparison: Comparison) -> list[Table]:
    """(title, header, rows) of every table: the settings, success by suite and by task, each suite's costs."""
    columns = comparison.columns
    at = {(r["suite"], r["batch"]): r for r in comparison.suites}
    names = [c.name for c in columns]
    suites = list(dict.fromkeys(r["suite"] for r in comparison.suites))
    made: list[Table] = [
        ("Batches", ["", *names], [[key, *(c.settings[key] for c in columns)] for key in SETTING_ROWS])
    ]
    success = [[suite, *(_success_cell(at.get((suite, n))) for n in names)] for suite in suites]
    made.append(("Success rate by suite (95 % Wilson interval, solved/runs)", ["suite", *names], success))
    by_task = {(r["task"], r["batch"]): r for r in comparison.tasks}
    tasks = list(dict.fromkeys(r["task"] for r in comparison.tasks))
    rows = [[task, *(_task_cell(by_task.get((task, n))) for n in names)] for task in tasks]
    made.append(("Success by task (solved/runs, mean tries of the solved)", ["task", *names], rows))
    for suite in suites:
        rows = [[label, *(_cost_cell(at.get((suite, n)), key) for n in names)] for label, key, _ in COSTS]
        made.append((f"{suite}: per solved run", ["", *names], rows))
    return made


def _markdown(comparison: Comparison, made: list[Table]) -> str:
    md = [f"# {TITLE}", ""]
    md += [f"> **Warning:** {_md(w)}" for w in comparison.warnings] + ([""] if comparison.warnings else [])
    for title, header, rows in made:
        md += [f"## {_md(title)}", "", "| " + " | ".join(map(_md, header)) + " |", "|" + "---|" * len(header)]
        md += ["| " + " | ".join(map(_md, row)) + " |" for row in rows] + [""]
    return "\n".join(md)


def _html(comparison: Comparison, made: list[Table]) -> str:
    body = "".join(f'<p class="warning"><b>Warning:</b> {html.escape(w)}</p>' for w in comparison.warnings)
    for title, header, rows in made:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        cells = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows)
        body += f"<h2>{html.escape(title)}</h2><table><thead><tr>{head}</tr></thead><tbody>{cells}</tbody></table>"
    return (
        f'<!doctype html><html lang="en"><head><meta charset="utf-8"><title>{TITLE}</title>'
        f"<style>{STYLE}{WARNING_STYLE}</style></head><body><h1>{TITLE}</h1>{body}</body></html>\n"
    )


def write_pages(comparison: Comparison, out: Path) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    made = tables(comparison)
    (out / "comparison.md").write_text(_markdown(comparison, made))
    (out / "comparison.html").write_text(_html(comparison, made))
    settings = [s.replace(" ", "_") for s in SETTING_ROWS]
    suites = [{**r, **{s.replace(" ", "_"): r[s] for s in SETTING_ROWS}} for r in comparison.suites]
    columns = ["suite", "batch", *settings, "runs", "solved", "success_rate", "ci95_low", "ci95_high"]
    columns += [f"{key}_per_solved" for _, key, _ in COSTS] + ["cost_reported"]
    (out / "comparison.csv").write_text(to_csv(suites, columns))
    task_columns = ["benchmark", "task", "batch", "seeds", "runs", "solved", "tries_to_success_mean"]
    task_columns += ["tool_calls_per_solved", "seconds_per_solved"]
    (out / "comparison_tasks.csv").write_text(to_csv(comparison.tasks, task_columns))
    return {
        "markdown": out / "comparison.md",
        "html": out / "comparison.html",
        "csv": out / "comparison.csv",
        "tasks_csv": out / "comparison_tasks.csv",
    }


def write_comparison(batches: list[Path], out: Path, all_runs: bool = False) -> dict[str, Path]:
    """Compare `batches` (`faea.launcher.compare.compare`) and write the pages under `out`."""
    return write_pages(compare(batches, all_runs), out)
