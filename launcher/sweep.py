"""A robustness sweep: the same batch at each point of a --perturb grid, and success against the size.

``faea batch --perturb noise=0/0.005/0.01/0.02/0.04`` runs every task x seed at each setting into
``<out>/perturb-<setting>/`` (each resumable on its own), then writes ``robustness-<benchmark>``
as Markdown, CSV and an SVG plot: the success rate (overall and per category) against the
perturbation, with the audit's flagged runs and the safety violations per setting beside it.
"""

from __future__ import annotations

import csv
import io
from html import escape
from pathlib import Path
from typing import Any

from faea.server.session.perturb import Perturbation

PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")


def point_folder(out: Path, point: Perturbation | None) -> Path:
    return out / f"perturb-{point.label() if point is not None else 'none'}"


def varied_keys(points: list[Perturbation | None]) -> list[str]:
    """The settings that differ between the points (what the sweep is over)."""
    described = [p.describe() if p is not None else {} for p in points]
    keys = sorted({k for d in described for k in d})
    return [k for k in keys if len({d.get(k, 0) for d in described}) > 1]


def _rate(metas: list[dict[str, Any]]) -> float | None:
    return round(sum(bool(m.get("success")) for m in metas) / len(metas), 3) if metas else None


def sweep_rows(finished: list[tuple[Perturbation | None, list[dict[str, Any]]]]) -> list[dict[str, Any]]:
    """One row per setting: its varied values, runs, success rate overall and per category."""
    keys = varied_keys([p for p, _ in finished])
    categories = sorted({m.get("category", "") for _, metas in finished for m in metas} - {""})
    rows = []
    for point, metas in finished:
        described = point.describe() if point is not None else {}
        row: dict[str, Any] = {"perturbation": point.label() if point is not None else "none"}
        row.update({k: described.get(k, 0) for k in keys})
        row.update(runs=len(metas), success_rate=_rate(metas))
        if len(categories) > 1:
            row.update({f"success_{c}": _rate([m for m in metas if m.get("category") == c]) for c in categories})
        row["audit_flagged"] = sum((m.get("audit") or {}).get("passed") is False for m in metas)
        row["safety_violations"] = sum(int(m.get("safety_violations") or 0) for m in metas)
        rows.append(row)
    return rows


def sweep_metas(folder: Path, manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """Every run one setting asked for: its meta.json (where it started) with its category and
    success as the report counts them (a run that errored or never started is a failure)."""
    import json

    from faea.launcher.report import collect_runs

    metas = []
    for row in collect_runs(folder, manifest):
        meta_path = Path(row["folder"]) / "meta.json" if row["folder"] else None
        meta = json.loads(meta_path.read_text()) if meta_path is not None and meta_path.exists() else {}
        metas.append({**meta, "category": row["category"], "success": bool(row["success"])})
    return metas


def write_sweep(
    finished: list[tuple[Perturbation | None, list[dict[str, Any]]]], out: Path, name: str
) -> tuple[Path, Path, Path]:
    """``<name>.md``, ``.csv`` and ``.svg`` in `out`; returns their paths."""
    rows = sweep_rows(finished)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    csv_path, md_path, svg_path = out / f"{name}.csv", out / f"{name}.md", out / f"{name}.svg"
    csv_path.write_text(buffer.getvalue())
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join("–" if r.get(c) is None else str(r.get(c)) for c in columns) + " |" for r in rows]
    md_path.write_text("\n".join(lines) + "\n")
    keys = varied_keys([p for p, _ in finished])
    axis = keys[0] if len(keys) == 1 else None
    xs = [float(r[axis]) for r in rows] if axis else [float(i) for i in range(len(rows))]
    series = {"all": [(x, r["success_rate"]) for x, r in zip(xs, rows, strict=True)]}
    for column in (c for c in columns if c.startswith("success_") and c != "success_rate"):
        series[column.removeprefix("success_")] = [(x, r[column]) for x, r in zip(xs, rows, strict=True)]
    x_label = f"{axis} ({_UNIT.get(axis, '')})" if axis else "setting"
    ticks = None if axis else [r["perturbation"] for r in rows]
    svg_path.write_text(line_plot(series, x_label, "success rate", f"{name}: success against the perturbation", ticks))
    return md_path, csv_path, svg_path


_UNIT = {"noise": "m", "rot": "deg", "yaw": "deg", "bias": "m", "latency": "control steps", "drop": "probability"}


def line_plot(
    series: dict[str, list[tuple[float, float | None]]],
    x_label: str,
    y_label: str,
    title: str,
    x_ticks: list[str] | None = None,
    plot_width: int = 480,
    height: int = 400,
) -> str:
    """A small SVG line chart (y from 0 to 1), legend on the right, with no plotting library."""
    left, top, bottom = 60, 40, 50
    right = 50 + 7 * max((len(name) for name in series), default=0)  # room for the legend (~7 px a character)
    width = left + plot_width + right
    xs = sorted({x for points in series.values() for x, _ in points}) or [0.0, 1.0]
    x0, x1 = xs[0], xs[-1] if xs[-1] > xs[0] else xs[0] + 1.0

    def px(x: float) -> float:
        return left + (x - x0) / (x1 - x0) * (width - left - right)

    def py(y: float) -> float:
        return top + (1.0 - y) * (height - top - bottom)

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" '
        f'font-size="12"><rect width="100%" height="100%" fill="white"/>',
        f'<text x="{(left + width - right) / 2}" y="20" text-anchor="middle" font-size="14">{escape(title)}</text>',
    ]
    for tick in (0.0, 0.25, 0.5, 0.75, 1.0):
        y = py(tick)
        parts.append(f'<line x1="{left}" y1="{y}" x2="{width - right}" y2="{y}" stroke="#ddd"/>')
        parts.append(f'<text x="{left - 8}" y="{y + 4}" text-anchor="end">{tick:g}</text>')
    for i, x in enumerate(xs):
        label = x_ticks[i] if x_ticks and i < len(x_ticks) else f"{x:g}"
        parts.append(f'<text x="{px(x)}" y="{height - bottom + 18}" text-anchor="middle">{escape(label)}</text>')
    parts.append(
        f'<text x="{(left + width - right) / 2}" y="{height - 10}" text-anchor="middle">{escape(x_label)}</text>'
    )
    parts.append(
        f'<text x="15" y="{(top + height - bottom) / 2}" text-anchor="middle" '
        f'transform="rotate(-90 15 {(top + height - bottom) / 2})">{escape(y_label)}</text>'
    )
    for i, (name, points) in enumerate(series.items()):
        colour = PALETTE[i % len(PALETTE)]
        drawn = [(px(x), py(y)) for x, y in points if y is not None]
        if len(drawn) > 1:
            path = " ".join(f"{x:.1f},{y:.1f}" for x, y in drawn)
            parts.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="2"/>')
        parts += [f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3.5" fill="{colour}"/>' for x, y in drawn]
        legend_y = top + 10 + 18 * i
        parts.append(f'<rect x="{width - right + 15}" y="{legend_y - 8}" width="12" height="4" fill="{colour}"/>')
        parts.append(f'<text x="{width - right + 32}" y="{legend_y}">{escape(name)}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"
