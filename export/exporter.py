"""One `faea export` invocation: the options, the runs qualified and re-run, the sinks written, and
the record of what went where (``<out>/export.json``). The package's face (`faea.export`) re-exports
what callers use."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import anyio

from faea.contract.errors import FaeaError
from faea.export.quality import QualityReport
from faea.export.sources import Candidate, failed_tries, find_runs, qualify
from faea.export.trace import EpisodeTrace, TraceError, trace_episode
from faea.server.files import write_json
from faea.server.worker.pool import WorkerPool

FORMATS = ("lerobot", "hdf5", "maniskill")
LAYOUTS = ("default", "gym")  # LeRobot's: the benchmark's usual layout, or `faea/Sim-v0`'s (`lerobot_gym`)


def default_parallel() -> int:
    """Episodes re-run at a time by default: a simulator per core, at most 4 (a LIBERO one is 1.5-2 GB)."""
    return max(1, min(4, os.cpu_count() or 1))


class ExportOptionError(FaeaError):
    """An export option that does not fit the runs (fps, format)."""


@dataclass(frozen=True)
class ExportOptions:
    format: str
    out: Path
    cameras: tuple[str, ...] | None = None  # None: a scene and a wrist camera (`trace.default_cameras`)
    size: tuple[int, int] | None = None  # width, height; None: the layout's own (`image_size`)
    fps: float | None = None  # LeRobot only; None: the control rate
    parallel: int = field(default_factory=lambda: default_parallel())  # episodes re-run at a time, a simulator each
    # The images' render quality (`Adapter.render`): the benchmark's own, or "interactive" (faster, and what
    # `faea/Sim-v0` renders: the gym layout's default, so that a policy sees in `faea eval` what it trained on).
    quality: str | None = None
    layout: str = "default"  # LeRobot only: `LAYOUTS`

    @property
    def chosen_cameras(self) -> tuple[str, ...] | None:
        """The cameras to record: as asked; else none in the gym layout (state-based), else `trace.default_cameras`."""
        if self.cameras is not None:
            return self.cameras
        return () if self.layout == "gym" else None

    @property
    def chosen_quality(self) -> str:
        return self.quality or ("interactive" if self.layout == "gym" else "benchmark")

    include_failures: bool = False  # also every failed try's episode, each flagged ``outcome`` (not "success")


def faea_version() -> str:
    try:
        return version("faea")
    except PackageNotFoundError:
        return "0+unknown"


def _format_refusal(candidate: Candidate, fmt: str) -> str | None:
    benchmark = candidate.episode["benchmark"] if candidate.episode else None
    if fmt == "maniskill" and benchmark != "maniskill":
        return (
            f"the ManiSkill trajectory format holds ManiSkill episodes only (this is {benchmark}); use lerobot or hdf5"
        )
    if fmt == "hdf5" and benchmark == "maniskill":
        return "ManiSkill episodes go to ManiSkill's own trajectory format: use --format maniskill (or lerobot)"
    return None


DEFAULT_SIZE = (128, 128)


def image_size(options: ExportOptions, benchmark: str) -> tuple[int, int]:
    """The images' (width, height): as asked, else the layout's own (the community LIBERO LeRobot
    datasets' 256x256, 128x128 otherwise: LIBERO's own HDF5 files are 128x128)."""
    if options.size is not None:
        return options.size
    if options.format == "lerobot" and benchmark == "libero" and options.layout == "default":
        from faea.export.lerobot_libero import SIZE

        return SIZE
    return DEFAULT_SIZE


def frame_step(control_hz: float, fps: float | None) -> tuple[int, int]:
    """(LeRobot fps, control steps per frame): fps must divide the control rate."""
    if fps is None or abs(fps - control_hz) < 1e-6:
        return round(control_hz), 1
    every = control_hz / fps
    if fps > control_hz or abs(every - round(every)) > 1e-6:
        valid = ", ".join(
            f"{control_hz / k:g}" for k in range(1, 9) if abs(control_hz / k - round(control_hz / k)) < 1e-6
        )
        raise ExportOptionError(f"--fps {fps:g} does not divide the control rate of {control_hz:g} Hz; valid: {valid}")
    return round(fps), round(every)


class Exporter:
    """One `faea export` invocation: sinks per dataset, the record of what was exported."""

    def __init__(self, options: ExportOptions, candidates: list[Candidate]) -> None:
        self.options = options
        self.exported: list[dict[str, Any]] = []
        self.refused: list[dict[str, Any]] = []
        self.tasks: dict[str, set[str]] = {}  # benchmark -> its tasks among the runs
        for c in candidates:
            if c.episode:
                self.tasks.setdefault(c.episode["benchmark"], set()).add(c.episode["task"])
        options.out.mkdir(parents=True, exist_ok=True)
        # What the simulators and the LeRobot writer print goes here, not over the progress bar.
        self.log = open(options.out / "export.log", "ab")  # noqa: SIM115 - closed in close()/abort()
        self._sinks: dict[str, Any] = {}
        # Warm simulators: an episode's re-run starts from a process that keeps its imports, and its
        # scene when the task is the same (reset, proven equal to a new one: `faea.server.worker.pool`).
        self.workers = WorkerPool(max(1, options.parallel), log=self.log)
        self._created: set[Path] = set()  # files and folders this export began: appended to, never others
        self.quality = QualityReport()  # what the exported episodes hold (`faea.export.quality`)

    def _fresh(self, path: Path) -> Path:
        if path not in self._created:
            if path.exists():
                raise FaeaError(f"{path} already exists (an earlier export?); choose another --out")
            self._created.add(path)
        return path

    def provenance(self, benchmark: str, task: str | None = None) -> dict[str, Any]:
        record = {"faea_version": faea_version(), "benchmark": benchmark, "format": self.options.format}
        return {**record, "task": task} if task else record

    async def trace(self, candidate: Candidate) -> EpisodeTrace:
        assert candidate.episode is not None
        fmt = self.options.format
        return await trace_episode(
            candidate.folder,
            candidate.episode,
            cameras=self.options.chosen_cameras,
            size=image_size(self.options, candidate.episode["benchmark"]),
            restart=fmt == "hdf5",
            sim_states=fmt in ("hdf5", "maniskill"),
            quality=self.options.chosen_quality,
            workers=self.workers,
        )

    async def write(self, candidate: Candidate, trace: EpisodeTrace) -> None:
        assert candidate.episode is not None
        episode, fmt = candidate.episode, self.options.format
        benchmark, task = episode["benchmark"], episode["task"]
        source = {
            "run": str(candidate.folder),
            "task": task,
            "seed": episode["seed"],
            "episode_digest": episode.get("actions_digest"),
            "instruction": trace.head.instruction,
            "steps": trace.steps,
            "try": episode.get("try"),
            "outcome": candidate.outcome,  # the flag: "success", or a failed try's "failed" / "spoiled"
        }
        out = self.options.out
        if fmt == "lerobot":
            sink = self._sinks.get(self._sink_key(benchmark, task)) or self._lerobot_sink(
                benchmark, task, trace.head.control_hz
            )
            await sink.add(trace, source)
            where = {"dataset": str(sink.root), "episode_index": len(sink.episodes) - 1}
        elif fmt == "hdf5":
            from faea.export.hdf5 import append_demo, task_file_name

            path = self._fresh(out / benchmark / task_file_name(task))
            where = {"dataset": str(path), "demo": append_demo(path, trace, self.provenance(benchmark, task))}
        else:
            from faea.export.maniskill import append_trajectory

            folder = self._fresh(out / "maniskill" / task)
            where = {
                "dataset": str(folder),
                "trajectory": append_trajectory(folder, trace, self.provenance(benchmark, task)),
            }
        self.exported.append({**source, **where})
        self.quality.add(trace)

    def _sink_key(self, benchmark: str, task: str) -> str:
        """The dataset an episode goes to: one per benchmark, or one per task in the gym layout."""
        return f"{benchmark}/{task.replace('/', '_')}" if self.options.layout == "gym" else benchmark

    def _lerobot_sink(self, benchmark: str, task: str, control_hz: float) -> Any:
        from faea.export.lerobot_export import LeRobotSink

        if benchmark == "libero" and self.options.fps is None and self.options.layout == "default":
            # the community layout's own declaration
            from faea.export.lerobot_libero import FPS

            fps, every = FPS, 1
        else:
            fps, every = frame_step(control_hz, self.options.fps)
        key = self._sink_key(benchmark, task)
        sink = LeRobotSink(
            self.options.out / key,
            benchmark,
            fps,
            every,
            with_environment=len(self.tasks.get(benchmark, ())) == 1,
            log=self.log,
            layout=self.options.layout,
            repo_id=f"faea/{key.replace('/', '-')}",
        )
        self._sinks[key] = sink
        return sink

    async def close(self) -> list[str]:
        datasets = []
        await self.workers.close()
        for benchmark, sink in self._sinks.items():
            root = await sink.close(self.provenance(benchmark))
            if root is not None:
                datasets.append(str(root))
        self.log.close()
        return datasets

    async def abort(self) -> None:
        await self.workers.close()
        for sink in self._sinks.values():
            await sink.abort()
        self.log.close()


Progress = Callable[[int, int], None]  # (episodes done, episodes to do)


async def _trace_window(exporter: Exporter, window: list[Candidate]) -> list[EpisodeTrace | TraceError]:
    """Re-run the window's episodes at once, each in its own simulator process."""
    traced: list[EpisodeTrace | TraceError] = [TraceError("not run")] * len(window)

    async def one(index: int, candidate: Candidate) -> None:
        try:
            traced[index] = await exporter.trace(candidate)
        except TraceError as exc:
            traced[index] = exc

    async with anyio.create_task_group() as group:
        for index, candidate in enumerate(window):
            group.start_soon(one, index, candidate)
    return traced


async def _export_all(exporter: Exporter, ready: list[Candidate], parallel: int, progress: Progress) -> list[str]:
    """Re-run `parallel` episodes at a time; write them in their order (demo and episode numbers follow it)."""
    done = 0
    progress(done, len(ready))  # the bar's clock starts now, not when the first episode is written
    for start in range(0, len(ready), parallel):
        window = ready[start : start + parallel]
        traced = await _trace_window(exporter, window)
        for candidate, result in zip(window, traced, strict=True):
            if isinstance(result, EpisodeTrace):
                await exporter.write(candidate, result)
            else:
                exporter.refused.append({"run": candidate.label, "reason": str(result)})
            done += 1
            progress(done, len(ready))
    return await exporter.close()


async def export_runs(
    paths: list[Path], options: ExportOptions, progress: Progress = lambda done, total: None
) -> dict[str, Any]:
    """Export every qualifying run under `paths`; returns (and writes to export.json) the record."""
    if options.format not in FORMATS:
        raise ExportOptionError(f"unknown format {options.format!r}; valid formats: {', '.join(FORMATS)}")
    if options.layout not in LAYOUTS:
        raise ExportOptionError(f"unknown layout {options.layout!r}; valid layouts: {', '.join(LAYOUTS)}")
    if options.layout != "default" and options.format != "lerobot":
        raise ExportOptionError(f"--layout {options.layout} is a LeRobot layout: add --format lerobot, or leave it out")
    if options.format == "lerobot":
        from faea.export.lerobot_export import lerobot_python

        lerobot_python()  # fail before any work when the LeRobot environment is missing
    started = time.perf_counter()
    folders = find_runs(paths)
    candidates = [qualify(folder) for folder in folders]
    if options.include_failures:
        candidates += [failed for folder in folders for failed in failed_tries(folder)]
    exporter = Exporter(options, candidates)
    ready = []
    for candidate in candidates:
        reason = candidate.refusal or _format_refusal(candidate, options.format)
        if reason:
            exporter.refused.append({"run": candidate.label, "reason": reason})
        else:
            ready.append(candidate)
    try:
        datasets = await _export_all(exporter, ready, max(1, options.parallel), progress)
    except BaseException:
        with anyio.CancelScope(shield=True):
            await exporter.abort()
        raise
    datasets += sorted({e["dataset"] for e in exporter.exported if options.format != "lerobot"})
    record = {
        "format": options.format,
        "faea_version": faea_version(),
        "runs": len(folders),
        "exported": exporter.exported,
        "refused": exporter.refused,
        "datasets": datasets,
        "episodes_exported": len(exporter.exported),
        "failed_tries_exported": sum(e["outcome"] != "success" for e in exporter.exported),
        "control_steps_exported": sum(e["steps"] for e in exporter.exported),
        "seconds": round(time.perf_counter() - started, 2),
        "quality": exporter.quality.summary(),
    }
    if exporter.quality.episodes:
        exporter.quality.write(options.out)
    write_json(options.out / "export.json", record)
    return record
