"""`faea data`: what the successful runs under some folders would give as training data, measured
without writing a dataset (`faea.export.quality`).

The runs are chosen as `faea export` chooses them (successful, replay-verified, untampered; the rest
listed with their reason), and each episode is re-run the same way, without cameras, on warm
simulator workers; an episode whose success does not reproduce is refused here too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from faea.export.exporter import DEFAULT_SIZE, Progress, _trace_window, default_parallel
from faea.export.quality import QualityReport
from faea.export.sources import Candidate, find_runs, qualify
from faea.export.trace import EpisodeTrace, trace_episode
from faea.server.worker.pool import WorkerPool


class _Tracer:
    """Re-runs episodes without images (`_trace_window` calls `trace`)."""

    def __init__(self, parallel: int, log: Any) -> None:
        self.workers = WorkerPool(parallel, log=log)

    async def trace(self, candidate: Candidate) -> EpisodeTrace:
        assert candidate.episode is not None
        return await trace_episode(
            candidate.folder, candidate.episode, cameras=(), size=DEFAULT_SIZE, workers=self.workers
        )


async def measure_runs(
    paths: list[Path], parallel: int | None = None, log: Any = None, progress: Progress = lambda done, total: None
) -> tuple[QualityReport, list[dict[str, str]]]:
    """The quality report of every qualifying run under `paths`, and the runs refused with their reasons."""
    candidates = [qualify(folder) for folder in find_runs(paths)]
    refused = [{"run": c.label, "reason": c.refusal} for c in candidates if c.refusal]
    ready = [c for c in candidates if not c.refusal]
    report = QualityReport()
    tracer = _Tracer(max(1, parallel or default_parallel()), log)
    try:
        progress(0, len(ready))
        for start in range(0, len(ready), tracer.workers.size):
            window = ready[start : start + tracer.workers.size]
            for candidate, result in zip(window, await _trace_window(tracer, window), strict=True):  # type: ignore[arg-type]
                if isinstance(result, EpisodeTrace):
                    report.add(result)
                else:
                    refused.append({"run": candidate.label, "reason": str(result)})
            progress(min(start + len(window), len(ready)), len(ready))
    finally:
        await tracer.workers.close()
    return report, refused
