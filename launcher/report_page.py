"""The report's page: plots (matplotlib, PNG) and one Markdown and one HTML page that show them.

The HTML page is self-contained but for its PNGs, which sit beside it (``report/*.png``), and the
runs it links (each row links its run folder, and shows its video where the run has one), so the
batch folder opens in any browser and can be copied as a whole. Columns carry readable names on the
pages (`LABELS`); the CSV files keep the field names. A plot with nothing to show (turns and tokens
of the scripted agent) is left out, not drawn empty.
"""

from __future__ import annotations

import html
import os
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

from faea.launcher.report_columns import RUN_COLUMNS, SUMMARY_COLUMNS, TASK_COLUMNS

FAILED = ("failed", "errored", "unfinished", "not_started")
_SHOWN_RUN_COLUMNS = [c for c in RUN_COLUMNS if c not in ("folder", "benchmark", "prompt", "agent")]
LABELS = {
    "category": "category",
    "runs": "runs",
    "tasks": "tasks",
    "seeds": "seeds",
    "solved": "solved",
    "failed": "failed",
    "errored": "errored",
    "unfinished": "unfinished",
    "success_rate": "success rate",
    "success_rate_seed_mean": "per-seed mean",
    "success_rate_seed_ci95": "± 95 % CI (seeds)",
    "tries_to_success_mean": "tries to success",
    "tool_calls_per_run": "tool calls / run",
    "turns_per_run": "turns / run",
    "output_tokens_per_run": "output tokens / run",
    "cost_usd_per_run": "USD / run",
    "minutes_per_run": "minutes / run",
    "steps_to_success_median": "steps to success (median)",
    "steps": "steps to success",
    "task": "task",
    "seed": "seed",
    "status": "status",
    "success": "solved",
    "stop_reason": "stop reason",
    "tries": "tries",
    "tool_errors": "tool errors",
    "input_tokens": "input tokens",
    "output_tokens": "output tokens",
    "cost_usd": "USD",
    "minutes": "minutes",
    "model": "model",
    "folder": "run",
}


def _per_task(rows: list[dict[str, Any]], key: str) -> tuple[list[str], list[float], list[float]]:
    """Tasks in order, the mean of `key` across their seeds, and the spread (stdev, 0 for one seed)."""
    values: dict[str, list[float]] = defaultdict(list)
    for row in rows:
        if isinstance(row.get(key), int | float):
            values[row["task"]].append(float(row[key]))
    tasks = sorted(values)
    means = [statistics.mean(values[t]) for t in tasks]
    spreads = [statistics.stdev(values[t]) if len(values[t]) > 1 else 0.0 for t in tasks]
    return tasks, means, spreads


def _figure(width: float, height: float) -> Any:
    import matplotlib

    matplotlib.use("Agg")  # no display: files only
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(width, height), dpi=100)
    return plt, figure, axes


def _plain(label: str) -> str:
    """A label matplotlib draws as written: a `$` would start its math mode."""
    return label.replace("$", "\\$")


def _task_bars(path: Path, rows: list[dict[str, Any]], key: str, label: str, title: str) -> Path | None:
    """Per-task bars of `key`; None (no plot) when no run recorded a non-zero value of it."""
    tasks, means, spreads = _per_task(rows, key)
    if not any(means):
        return None
    plt, figure, axes = _figure(max(6.0, 0.35 * len(tasks) + 2), 4.0)
    axes.bar(range(len(tasks)), means, yerr=spreads, color="#4C72B0", capsize=2)
    axes.set_xticks(range(len(tasks)), [_plain(t) for t in tasks], rotation=60, ha="right", fontsize=8)
    axes.set_ylabel(label)
    axes.set_title(title)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
    return path


def plots(folder: Path, rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> dict[str, Path]:
    """Every plot of the report that has something to show, by title."""
    made: dict[str, Path] = {}
    categories = [s for s in summary if not str(s["category"]).startswith("all")] or summary
    plt, figure, axes = _figure(max(5.0, 1.0 * len(categories) + 2), 4.0)
    names = [_plain(str(s["category"])) for s in categories]
    rates = [s["success_rate"] for s in categories]
    spread = [s["success_rate_seed_ci95"] or 0.0 for s in categories]
    # The interval of a rate, cut to the rates there can be: [0, 1].
    errors = [
        [min(r, e) for r, e in zip(rates, spread, strict=True)],
        [min(1 - r, e) for r, e in zip(rates, spread, strict=True)],
    ]
    axes.bar(names, rates, yerr=errors, color="#55A868", capsize=4)
    for x, (s, rate, up) in enumerate(zip(categories, rates, errors[1], strict=True)):
        # Above the bar and its error bar, where nothing else is drawn.
        axes.text(
            x, min(rate + up + 0.03, 1.04), f"{s['solved']}/{s['runs']} runs", ha="center", va="bottom", fontsize=9
        )
    axes.set_ylim(0, 1.12)
    axes.set_ylabel("solved runs / all runs")
    axes.set_title("Success by category\n(error bars: 95 % CI across seeds)", fontsize=10)
    figure.tight_layout()
    made["Success by category"] = folder / "success_by_category.png"
    figure.savefig(made["Success by category"])
    plt.close(figure)

    tries = [r["tries_to_success"] for r in rows if isinstance(r.get("tries_to_success"), int)]
    if tries:
        plt, figure, axes = _figure(5.0, 3.5)
        top = max(tries)
        axes.hist(tries, bins=range(1, top + 2), align="left", rwidth=0.8, color="#8172B2")
        axes.set_xticks(range(1, top + 1))
        axes.set_xlabel("tries until the first success")
        axes.set_ylabel("solved runs")
        axes.set_title("Tries to success")
        figure.tight_layout()
        made["Tries to success"] = folder / "tries_to_success.png"
        figure.savefig(made["Tries to success"])
        plt.close(figure)

    for key, label, title, name in (
        ("tool_calls", "tool calls per run", "Tool calls per task (mean ± sd across seeds)", "tool_calls_per_task"),
        ("turns", "model turns per run", "Turns per task", "turns_per_task"),
        ("output_tokens", "output tokens per run", "Output tokens per task", "tokens_per_task"),
        ("minutes", "minutes per run", "Minutes per task", "minutes_per_task"),
    ):
        plot = _task_bars(folder / f"{name}.png", rows, key, label, title)
        if plot is not None:
            made[title.split(" (")[0]] = plot
    return made


def _cell(value: Any) -> str:
    return "–" if value is None or value == "" else str(value)


def _md(text: str) -> str:
    """Text for a Markdown table cell: no HTML a renderer would run, no pipe that splits the cell."""
    return html.escape(text, quote=False).replace("|", "\\|").replace("\n", " ")


def _markdown_table(rows: list[dict[str, Any]], columns: list[str]) -> list[str]:
    lines = ["| " + " | ".join(LABELS.get(c, c) for c in columns) + " |", "|" + "---|" * len(columns)]
    return lines + ["| " + " | ".join(_md(_cell(r.get(c))) for c in columns) + " |" for r in rows]


def _kind(value: Any) -> str:
    return "num" if isinstance(value, int | float) or value is None else "text"


def _link(folder: Path, run: str) -> str:
    """A path from the report's folder to a run's folder, for an href."""
    return os.path.relpath(run, folder).replace(os.sep, "/") + "/"


def _film_of(run: Path) -> str | None:
    """A run's film, relative to its folder: its successful try (``video.mp4``), else its last failed try's
    (``videos/try-N.mp4``, filmed by replay after the run); None without one."""
    if (run / "video.mp4").exists():
        return "video.mp4"
    numbered = {p: p.stem.removeprefix("try-") for p in run.glob("videos/try-*.mp4")}
    failures = sorted((p for p, n in numbered.items() if n.isdigit()), key=lambda p: int(numbered[p]))
    return f"videos/{failures[-1].name}" if failures else None


def _html_cell(folder: Path, row: dict[str, Any], column: str) -> str:
    value = row.get(column)
    if column == "folder" and value:
        where = _link(folder, str(value))
        video = _film_of(Path(value))
        clip = (
            f"<video src='{html.escape(where + video)}' preload='metadata' muted controls width='160'></video><br>"
            if video
            else ""
        )
        return f"<td class='text'>{clip}<a href='{html.escape(where)}'>{html.escape(Path(value).name)}</a></td>"
    if column == "task" and row.get("folder"):
        where = _link(folder, str(row["folder"]))
        return f"<td class='text'><a href='{html.escape(where)}'>{html.escape(_cell(value))}</a></td>"
    return f"<td class='{_kind(value)}'>{html.escape(_cell(value))}</td>"


def html_table(folder: Path, rows: list[dict[str, Any]], columns: list[str], scroll: bool = False) -> str:
    head = "".join(f"<th>{html.escape(LABELS.get(c, c))}</th>" for c in columns)
    body = "".join(
        f"<tr class='{html.escape(str(r.get('status', '')))}'>"
        + "".join(_html_cell(folder, r, c) for c in columns)
        + "</tr>"
        for r in rows
    )
    table = f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    return f"<div class='scroll'>{table}</div>" if scroll else table


def _header_lines(head: dict[str, Any]) -> list[tuple[str, str]]:
    limits = ", ".join(f"{k} {v}" for k, v in head["limits"].items() if v is not None) or "–"
    return [
        ("benchmark", str(head["benchmark"])),
        ("agent", head["agent"]),
        ("model", head["model"]),
        ("prompt", head["prompt"]),
        ("tools", head["tools"]),
        ("limits", limits),
        ("seeds", ", ".join(map(str, head["seeds"]))),
        ("date", f"{head['started']} to {head['finished']}"),
        ("commit", str(head["commit"])),
        ("batch", head["batch"]),
    ]


STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 2em auto; max-width: 1600px; width: 94%; color: #222; }
dl { display: grid; grid-template-columns: max-content auto; gap: .2em 1em; } dt { font-weight: 600; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; margin: .5em 0 1.5em; font-size: 12px; }
th, td { border: 1px solid #ccc; padding: 3px 6px; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; }
tr.errored td, tr.unfinished td, tr.not_started td { background: #fde8e8; } tr.failed td { background: #fff6e0; }
figure { display: inline-block; margin: 0 1em 1em 0; } img { max-width: 100%; border: 1px solid #ddd; }
"""


def render(
    folder: Path,
    head: dict[str, Any],
    rows: list[dict[str, Any]],
    summary: list[dict[str, Any]],
    tasks: list[dict[str, Any]] | None = None,
) -> dict[str, Path]:
    tasks = tasks or []
    images = plots(folder, rows, summary)
    failed = [r for r in rows if r["status"] in FAILED]
    failed_columns = ["task", "seed", "status", "stop_reason", "folder"]
    title = f"faea results: {head['benchmark']}"

    md = [f"# {title}", ""]
    md += [f"- **{k}**: {_md(v)}" for k, v in _header_lines(head)]
    md += ["", "## Per category", "", "Errored, unfinished and never-started runs count as failures.", ""]
    md += _markdown_table(summary, SUMMARY_COLUMNS)
    md += ["", "## Per task", "", *_markdown_table(tasks, TASK_COLUMNS)]
    md += ["", f"## Runs that did not succeed ({len(failed)})", ""]
    md += _markdown_table(failed, failed_columns) if failed else ["none"]
    md += ["", "## Plots", ""] + [f"![{t}]({p.name})" for t, p in images.items()]
    md += ["", "## Every run", "", *_markdown_table(rows, [*_SHOWN_RUN_COLUMNS, "folder"])]
    (folder / "report.md").write_text("\n".join(md) + "\n")

    meta = "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in _header_lines(head))
    figures = "".join(
        f"<figure><img src='{html.escape(p.name)}' alt='{html.escape(t)}'><figcaption>{html.escape(t)}</figcaption></figure>"
        for t, p in images.items()
    )
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>{STYLE}</style></head><body>
<h1>{html.escape(title)}</h1><dl>{meta}</dl>
<h2>Per category</h2><p>Errored, unfinished and never-started runs count as failures.</p>
{html_table(folder, summary, SUMMARY_COLUMNS)}
<h2>Per task</h2>{html_table(folder, tasks, TASK_COLUMNS)}
<h2>Runs that did not succeed ({len(failed)})</h2>
{html_table(folder, failed, failed_columns) if failed else "<p>none</p>"}
<h2>Plots</h2>{figures}
<h2>Every run</h2>{html_table(folder, rows, [*_SHOWN_RUN_COLUMNS, "folder"], scroll=True)}
</body></html>
"""
    (folder / "report.html").write_text(page)
    return {"markdown": folder / "report.md", "html": folder / "report.html", **{p.stem: p for p in images.values()}}
