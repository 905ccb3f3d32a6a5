"""Export throughput and dataset size: MetaWorld and LIBERO, 2 cameras x 128x128, HDF5 and LeRobot.

Solves a few episodes with the scripted agent (`faea run`'s code path), then exports them with
`faea export`'s code path and prints, per benchmark, format and setting: episodes per minute (wall
clock, simulator start and the re-run included), control steps per second, and bytes per episode.
Settings, measured in one run on the same machine:

* ``cold, 1 at a time``: what the export did before (a fresh simulator process per episode, one
  episode at a time), at the benchmark's render quality;
* ``warm, parallel``: today's default (warm simulator processes, one episode per core), at both
  render qualities (``benchmark``: the benchmark's own shadows and antialiasing; ``interactive``).

Then, for one LIBERO episode, where the time goes: the simulator's start, the control steps without
cameras, and the frames at each quality. Writes bench/results/export_speed.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.contract.errors import UnavailableError
from faea.export import ExportOptions, default_parallel, export_runs
from faea.export.lerobot_export import lerobot_python
from faea.launcher.run import RunRequest, run_task, task_folder

CASES = {"metaworld": "pick-place-v3", "libero": "libero_object/0"}
SIZE = (128, 128)


def folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


async def solve_all(root: Path, seeds: int) -> dict[str, list[Path]]:
    runs: dict[str, list[Path]] = {}
    for benchmark, task in CASES.items():
        for seed in range(seeds):
            request = RunRequest(benchmark, task, seed, agent="scripted")
            folder = task_folder(root, request)
            meta = await run_task(request, folder, on_notice=lambda _: None)
            if meta["success"]:
                runs.setdefault(benchmark, []).append(folder)
    return runs


class ColdExport:
    """The export as it was: a fresh simulator process for every episode (no warm pool)."""

    def __enter__(self) -> ColdExport:
        import faea.export.exporter as export

        self._export, self._pool = export, export.WorkerPool

        class NoPool:
            def __init__(self, *_: Any, **__: Any) -> None:
                pass

            async def close(self) -> None:
                pass

        export.WorkerPool = NoPool  # type: ignore[assignment,misc]
        self._trace = export.Exporter.trace

        async def trace(exporter: Any, candidate: Any) -> Any:
            from faea.export.trace import trace_episode

            fmt = exporter.options.format
            return await trace_episode(
                candidate.folder,
                candidate.episode,
                cameras=exporter.options.cameras,
                size=SIZE,
                restart=fmt == "hdf5",
                sim_states=fmt in ("hdf5", "maniskill"),
                quality=exporter.options.chosen_quality,
                log=exporter.log,
            )

        export.Exporter.trace = trace  # type: ignore[method-assign]
        return self

    def __exit__(self, *_: Any) -> None:
        self._export.WorkerPool = self._pool  # type: ignore[misc]
        self._export.Exporter.trace = self._trace  # type: ignore[method-assign]


async def one_export(folders: list[Path], out: Path, fmt: str, parallel: int, quality: str) -> dict[str, Any]:
    started = time.perf_counter()
    record = await export_runs(folders, ExportOptions(fmt, out, size=SIZE, parallel=parallel, quality=quality))
    seconds = time.perf_counter() - started
    episodes, steps = record["episodes_exported"], record["control_steps_exported"]
    size = sum(folder_bytes(Path(p)) if Path(p).is_dir() else Path(p).stat().st_size for p in record["datasets"])
    return {
        "episodes": episodes,
        "control_steps": steps,
        "seconds": round(seconds, 1),
        "episodes_per_minute": round(episodes / seconds * 60, 2),
        "steps_per_second": round(steps / seconds, 1),
        "bytes_per_episode": round(size / max(episodes, 1)),
    }


def where_the_time_goes(task: str = "libero_object/0") -> dict[str, float]:
    """One LIBERO simulator: its start, 100 control steps without cameras, and 2 x 128² frames per quality."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from faea.adapters.base import Action
    from faea.adapters.registry import get_benchmark

    started = time.perf_counter()
    adapter = get_benchmark("libero").make(task)
    build = time.perf_counter() - started
    hold = Action(position=tuple(adapter.hand_position()), gripper=-1.0)
    started = time.perf_counter()
    for _ in range(100):
        adapter.apply(hold)
    step_ms = (time.perf_counter() - started) * 10
    timings = {"simulator_start_s": round(build, 2), "control_step_ms": round(step_ms, 1)}
    for quality in ("benchmark", "interactive"):
        for camera in ("agentview", "robot0_eye_in_hand"):
            adapter.render(camera, *SIZE, quality)  # the renderer is made on first use
        started = time.perf_counter()
        for _ in range(10):
            for camera in ("agentview", "robot0_eye_in_hand"):
                adapter.render(camera, *SIZE, quality)
        timings[f"frame_ms_{quality}"] = round((time.perf_counter() - started) * 50, 1)
    adapter.close()
    return timings


async def main(seeds: int) -> dict:
    formats = ["hdf5"]
    try:
        lerobot_python()
        formats.append("lerobot")
    except UnavailableError as exc:
        print(f"lerobot skipped: {exc}")
    parallel = default_parallel()
    settings = [("cold, 1 at a time", 1, "benchmark", True)]
    settings += [(f"warm, {parallel} at a time", parallel, q, False) for q in ("benchmark", "interactive")]
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        runs = await solve_all(root / "runs", seeds)
        for benchmark, folders in runs.items():
            for fmt in formats:
                for index, (label, workers, quality, cold) in enumerate(settings):
                    out = root / f"{benchmark}-{fmt}-{index}"
                    if cold:
                        with ColdExport():
                            row = await one_export(folders, out, fmt, workers, quality)
                    else:
                        row = await one_export(folders, out, fmt, workers, quality)
                    row = {"benchmark": benchmark, "format": fmt, "setting": label, "quality": quality, **row}
                    rows.append(row)
                    print(
                        f"{benchmark:<10} {fmt:<8} {label:<18} {quality:<12} {row['episodes']} episodes in "
                        f"{row['seconds']} s: {row['episodes_per_minute']} episodes/min, "
                        f"{row['bytes_per_episode'] / 1e6:.2f} MB/episode",
                        flush=True,
                    )
    timings = where_the_time_goes()
    print("one LIBERO simulator:", timings)
    summary = {"cameras": 2, "image_size": list(SIZE), "cpus": os.cpu_count(), "rows": rows, "libero_timings": timings}
    save("export_speed", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=3, help="episodes per benchmark (seeds 0..N-1)")
    args = parser.parse_args()
    anyio.run(main, args.seeds)
