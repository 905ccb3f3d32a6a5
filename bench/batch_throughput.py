"""Batch throughput on one machine: per-run overhead, parallel speedup (local and Ray), LIBERO memory.

In one run, with the scripted agent on N MetaWorld tasks (default 20, seed 0, each with its replay
and video, exactly what `faea batch` does):

* cold: the local engine without its warm pool (every run starts `faea serve`, a simulator worker,
  and another worker for replay and video): the path `faea batch` took before the warm pool;
* local engine, --parallel 1 and 2: the wall time, and the per-run overhead beyond simulation;
* Ray engine on a local cluster (``ray.init(num_cpus=2)`` on loopback), --parallel 1 and 2;
* LIBERO: the peak resident memory (VmHWM) of one LIBERO simulator worker over sessions, their
  replays and videos (the MetaWorld rows report the same for MetaWorld).

"Simulation" is the time the simulator workers spent answering Reset, Step, CheckSuccess, Replay
(with the video's frames rendered and encoded as it runs) and StopRecording (round trips, summed by
the pool); building a simulator (Start) and starting a recording (ffmpeg, the first renderer of a
new model) count as overhead, with everything the batch process does. The cold path's overhead uses the warm run's simulation time (the scripted agent is
deterministic: the same steps either way). Ray's worker processes are started (and have imported
faea) before timing, as on a long-lived cluster; the first MetaWorld run on each still starts its
simulator. Goals (issue 13): overhead <= 1 s per run, parallel 2 >= 1.8x parallel 1.

`cores_busy` is CPU time (this process and every reaped child: workers, ffmpeg, `faea serve`) over
wall time. At --parallel 1 it is above 1 where rendering (Mesa's llvmpipe threads) and encoding
(ffmpeg) overlap the simulator: on an otherwise idle machine with C cores, the speedup from parallel
1 to 2 cannot exceed C / that. The load average shows how idle the machine was.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import anyio

from faea.adapters.base import TaskInfo
from faea.launcher.batch import Progress, run_batch, select_tasks
from faea.launcher.engines import LocalEngine
from faea.launcher.run import RunRequest

sys.path.insert(0, str(Path(__file__).parent))
from common import save

SIMULATION = ("Reset", "Step", "Replay", "Render", "CheckSuccess", "Observe", "StopRecording")


def quiet() -> Progress:
    return Progress(0, stream=open(os.devnull, "w"))


async def batch(engine: Any, benchmark: str, tasks: list[TaskInfo], seeds: list[int]) -> dict[str, Any]:
    """One batch into a fresh folder; wall seconds, runs solved, simulation seconds (local warm only)."""
    template = RunRequest(benchmark, tasks[0].id, agent="scripted")
    with tempfile.TemporaryDirectory() as out:
        cpu_before = cpu_seconds()
        started = time.perf_counter()
        async with engine:
            metas = await run_batch(template, tasks, seeds, Path(out), engine.capacity, quiet(), engine=engine)
            wall = time.perf_counter() - started
            pool = getattr(engine, "pool", None)
            simulation = sum(v for k, v in pool.seconds.items() if k in SIMULATION) if pool else None
            peak = {pid: vm_hwm_mb(pid) for pid in pool.idle_pids} if pool else {}
        cpu = cpu_seconds() - cpu_before  # the pool's workers (and their ffmpeg) are reaped by now
    runs = len(tasks) * len(seeds)
    row = {"runs": runs, "solved": sum(bool(m.get("success")) for m in metas), "wall_s": round(wall, 2)}
    row["wall_per_run_s"] = round(wall / runs, 3)
    if pool is not None or getattr(engine, "warm", None) is False:  # everything ran in our process family
        row["cpu_per_run_s"] = round(cpu / runs, 3)
        row["cores_busy"] = round(cpu / wall, 2)  # on an idle machine, parallel 1 caps the speedup at cores / this
    if simulation is not None and engine.capacity == 1:  # summed over parallel workers it is no wall time
        row["simulation_per_run_s"] = round(simulation / runs, 3)
        row["overhead_per_run_s"] = round((wall - simulation) / runs, 3)
    if pool:
        row["handoffs"], row["reused"], row["processes"] = pool.handoffs, pool.reused, len(pool.workers)
    if peak:
        row["worker_peak_rss_mb"] = max(peak.values())
    return row


def cpu_seconds() -> float:
    """CPU time of this process and of its reaped children (workers, their ffmpeg, `faea serve`)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def vm_hwm_mb(pid: int) -> float:
    """A process's peak resident memory (VmHWM), in MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return round(int(line.split()[1]) / 1024, 1)
    return 0.0


def load() -> list[float]:
    """The 1, 5 and 15 minute load averages: this machine's cores are shared, so say how busy it was."""
    return [round(v, 2) for v in os.getloadavg()]


def speedup(one: dict[str, Any], two: dict[str, Any]) -> float:
    return round(one["wall_s"] / two["wall_s"], 2)


async def local_part(tasks: list[TaskInfo], cold: bool) -> dict[str, Any]:
    result: dict[str, Any] = {}
    await batch(LocalEngine(1), "metaworld", tasks[:1], [0])  # this process imports mcp and the tools once
    if cold:
        result["cold_parallel_1"] = await batch(LocalEngine(1, warm=False), "metaworld", tasks, [0])
    result["local_parallel_1"] = await batch(LocalEngine(1), "metaworld", tasks, [0])
    result["local_parallel_2"] = await batch(LocalEngine(2), "metaworld", tasks, [0])
    result["local_speedup_1_to_2"] = speedup(result["local_parallel_1"], result["local_parallel_2"])
    if cold:
        simulation = result["local_parallel_1"]["simulation_per_run_s"]
        row = result["cold_parallel_1"]
        row["overhead_per_run_s"] = round(row["wall_per_run_s"] - simulation, 3)
    return result


async def ray_part(tasks: list[TaskInfo]) -> dict[str, Any]:
    import ray

    from faea.launcher.engines.ray_engine import RayEngine

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        fake = select_tasks("fake", ["all"])
        await batch(RayEngine(parallel=2), "fake", fake, [0, 1])
        result = {
            "ray_parallel_1": await batch(RayEngine(parallel=1), "metaworld", tasks, [0]),
            "ray_parallel_2": await batch(RayEngine(parallel=2), "metaworld", tasks, [0]),
        }
    finally:
        ray.shutdown()
    result["ray_speedup_1_to_2"] = speedup(result["ray_parallel_1"], result["ray_parallel_2"])
    return result


async def libero_part(task: str, seeds: list[int]) -> dict[str, Any]:
    from faea.adapters.registry import check_task

    row = await batch(LocalEngine(1), "libero", [check_task("libero", task)], seeds)
    return {"libero_session_memory": {"task": task, "seeds": seeds, **row}}


def report(result: dict[str, Any]) -> None:
    for key, value in result.items():
        if isinstance(value, dict):
            print(f"{key:>24}: " + ", ".join(f"{k}={v}" for k, v in value.items()))
        else:
            print(f"{key:>24}: {value}")
    local = result.get("local_parallel_1", {})
    if local:
        print(f"per-run overhead beyond simulation: {local['overhead_per_run_s']} s (goal <= 1 s)")
        print(f"local speedup parallel 1 -> 2: {result['local_speedup_1_to_2']}x (goal >= 1.8x)")
    if "ray_speedup_1_to_2" in result:
        print(f"ray speedup parallel 1 -> 2: {result['ray_speedup_1_to_2']}x")
    if "libero_session_memory" in result:
        print(f"peak memory per LIBERO session: {result['libero_session_memory'].get('worker_peak_rss_mb')} MiB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=20, help="MetaWorld tasks (default 20)")
    parser.add_argument("--no-local", action="store_true", help="skip the local engine (and the cold baseline)")
    parser.add_argument("--no-cold", action="store_true", help="skip the cold-path baseline")
    parser.add_argument("--no-ray", action="store_true")
    parser.add_argument("--no-libero", action="store_true")
    parser.add_argument("--libero-task", default="libero_object/0")
    parser.add_argument("--libero-seeds", type=int, nargs="+", default=[0, 1])
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # a local Ray cluster on loopback only
    for name in ("ANTHROPIC_API_KEY", "ANTHROPIC_AUTH_TOKEN", "CLAUDE_CODE_OAUTH_TOKEN"):
        os.environ.pop(name, None)  # the scripted agent, whatever this shell holds
    tasks = select_tasks("metaworld", ["all"])[: args.tasks]
    result: dict[str, Any] = {"cpus": os.cpu_count(), "load_before": load(), "tasks": [t.id for t in tasks]}
    if not args.no_local:
        result.update(anyio.run(local_part, tasks, not args.no_cold))
    if not args.no_ray:
        result.update(anyio.run(ray_part, tasks))
    if not args.no_libero:
        result.update(anyio.run(libero_part, args.libero_task, args.libero_seeds))
    result["load_after"] = load()
    report({k: v for k, v in result.items() if k != "tasks"})
    print(f"saved {save('batch_throughput', result)}")


if __name__ == "__main__":
    main()
