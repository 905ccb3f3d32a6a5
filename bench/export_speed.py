"""Export throughput and dataset size: MetaWorld and LIBERO, 2 cameras x 128x128, LeRobot and HDF5.

Solves a few episodes with the scripted agent (`faea run`'s code path), then exports them with
`faea export`'s code path and prints, per benchmark and format: episodes per minute (wall clock,
worker start and the re-run included), control steps per second, and bytes per episode and per
control step on disk. Writes bench/results/export_speed.json.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import save

from faea.adapters.errors import UnavailableError
from faea.export import ExportOptions, export_runs
from faea.export.lerobot_export import lerobot_python
from faea.launcher.run import RunRequest, run_task, task_folder

CASES = {"metaworld": "pick-place-v3", "libero": "libero_object/0"}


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


async def main(seeds: int, parallel: int) -> dict:
    formats = ["hdf5"]
    try:
        lerobot_python()
        formats.insert(0, "lerobot")
    except UnavailableError as exc:
        print(f"lerobot skipped: {exc}")
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        runs = await solve_all(root / "runs", seeds)
        for benchmark, folders in runs.items():
            for fmt in formats:
                out = root / f"{benchmark}-{fmt}"
                started = time.perf_counter()
                record = await export_runs(folders, ExportOptions(fmt, out, size=(128, 128), parallel=parallel))
                seconds = time.perf_counter() - started
                episodes, steps = record["episodes_exported"], record["control_steps_exported"]
                size = sum(
                    folder_bytes(Path(p)) if Path(p).is_dir() else Path(p).stat().st_size for p in record["datasets"]
                )
                row = {
                    "benchmark": benchmark,
                    "format": fmt,
                    "episodes": episodes,
                    "control_steps": steps,
                    "seconds": round(seconds, 1),
                    "episodes_per_minute": round(episodes / seconds * 60, 2),
                    "steps_per_second": round(steps / seconds, 1),
                    "bytes_per_episode": round(size / max(episodes, 1)),
                    "bytes_per_step": round(size / max(steps, 1)),
                }
                rows.append(row)
                print(
                    f"{benchmark:<10} {fmt:<8} {episodes} episodes, {steps} steps in {row['seconds']} s: "
                    f"{row['episodes_per_minute']} episodes/min, {row['steps_per_second']} steps/s; "
                    f"{row['bytes_per_episode'] / 1e6:.2f} MB/episode ({row['bytes_per_step'] / 1e3:.1f} KB/step)",
                    flush=True,
                )
    summary = {"cameras": 2, "image_size": [128, 128], "parallel": parallel, "rows": rows}
    save("export_speed" if parallel == 1 else f"export_speed_parallel{parallel}", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=3, help="episodes per benchmark (seeds 0..N-1)")
    parser.add_argument("--parallel", type=int, default=1, help="episodes re-run at a time")
    args = parser.parse_args()
    anyio.run(main, args.seeds, args.parallel)
