"""Memory and latency of one long recorded step over HTTP, measured in one run.

One session films a 500-control-step `step` call at 1024x1024 (the fake benchmark films every
control step: 500 frames, 1.5 GB as raw RGB) while a second session keeps calling
`check_success`. Printed:

* peak RSS (VmHWM) of the server, of the filming session's worker and of its ffmpeg, and server +
  worker against the 1 GB budget and against the raw frames (goal: server + worker < 1 GB);
* the other session's `check_success` latency while the recording runs, against the same call on
  an idle server (median and worst case; goal: worst case < 1 s).
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import anyio
import httpx2
from mcp.client import Client
from mcp.client.streamable_http import streamable_http_client

sys.path.insert(0, str(Path(__file__).parent))
from common import save

SIZE = 1024
STEPS = 500
BUDGET_MB = 1024.0
CORNERS = ([-0.25, -0.25, 0.3], [0.25, 0.25, 0.3])  # the fake hand crosses between them in ~36 steps


def _peak_mb(pid: int) -> float:
    """The process's peak resident memory so far (VmHWM), in MiB."""
    status = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(r"VmHWM:\s+(\d+) kB", status).group(1)) / 1024  # type: ignore[union-attr]


def _children(pid: int, pattern: str) -> list[int]:
    found = subprocess.run(["pgrep", "-P", str(pid), "-f", pattern], capture_output=True, text=True).stdout.split()
    return [int(p) for p in found]


def _start_server(out: Path) -> tuple[subprocess.Popen[bytes], str]:
    log = out / "server.log"
    command = [sys.executable, "-m", "faea.cli", "serve", "--benchmark", "fake", "--task", "pick-place"]
    command += ["--transport", "http", "--port", "0", "--out", str(out), "--max-episode-steps", str(STEPS)]
    with open(log, "wb") as sink:
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=sink)
    deadline = time.monotonic() + 60
    while not (match := re.search(r"on (http://\S+/mcp)", log.read_text())):
        if process.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"the server did not start: {log.read_text()}")
        time.sleep(0.05)
    return process, match.group(1)


async def _latencies(client: Client, seconds: float | None, until: anyio.Event | None = None) -> list[float]:
    samples: list[float] = []
    started = time.perf_counter()
    while (until is None or not until.is_set()) and (seconds is None or time.perf_counter() - started < seconds):
        begun = time.perf_counter()
        await client.call_tool("check_success", {})
        samples.append(time.perf_counter() - begun)
        await anyio.sleep(0.02)
    return samples


async def measure(url: str, server_pid: int) -> dict:
    segments = [
        {"target": CORNERS[i % 2], "gripper": -1, "max_steps": 40, "tolerance": 0.005} for i in range(STEPS // 25)
    ]
    async with (
        httpx2.AsyncClient(timeout=600) as http_a,
        httpx2.AsyncClient(timeout=600) as http_b,
        Client(streamable_http_client(url, http_client=http_a), mode="legacy") as filming,
        Client(streamable_http_client(url, http_client=http_b), mode="legacy") as other,
    ):
        await other.call_tool("reset", {})
        idle = await _latencies(other, seconds=3.0)
        others = set(_children(server_pid, "faea.server.child"))
        await filming.call_tool("reset", {})
        (worker,) = set(_children(server_pid, "faea.server.child")) - others
        started = await filming.call_tool("record", {"action": "start", "width": SIZE, "height": SIZE})
        assert not started.is_error, started.content[0].text
        done = anyio.Event()
        result: dict = {}
        encoder_peak = [0.0]

        async def film() -> None:
            begun = time.perf_counter()
            first, *rest = segments
            reply = await filming.call_tool("step", {**first, "waypoints": rest})
            result.update(json.loads(reply.content[0].text), seconds=time.perf_counter() - begun)
            for encoder in _children(worker, "ffmpeg"):  # before the stop ends it
                encoder_peak[0] = max(encoder_peak[0], _peak_mb(encoder))
            done.set()

        async with anyio.create_task_group() as group:
            group.start_soon(film)
            busy = await _latencies(other, seconds=None, until=done)
        peaks = {"server": _peak_mb(server_pid), "worker": _peak_mb(worker)}
        stopped = json.loads((await filming.call_tool("record", {"action": "stop"})).content[0].text)
    return {"idle": idle, "busy": busy, "peaks": peaks, "encoder_peak": encoder_peak[0], "step": result, **stopped}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args()
    with tempfile.TemporaryDirectory() as out:
        process, url = _start_server(Path(out))
        try:
            run = anyio.run(measure, url, process.pid)
        finally:
            process.send_signal(signal.SIGTERM)
            process.wait(timeout=60)
    peaks = run["peaks"]
    total = peaks["server"] + peaks["worker"]
    raw_mb = run["frames"] * SIZE * SIZE * 3 / 2**20
    idle_ms = statistics.median(run["idle"]) * 1000
    busy_ms = statistics.median(run["busy"]) * 1000
    worst_ms = max(run["busy"]) * 1000
    steps = run["step"]["t"]
    print(
        f"recorded step: {steps} control steps, {run['frames']} frames at {SIZE}x{SIZE} in {run['step']['seconds']:.1f} s"
    )
    print(
        f"peak RSS: server {peaks['server']:.0f} MiB, worker {peaks['worker']:.0f} MiB, ffmpeg {run['encoder_peak']:.0f} MiB"
    )
    print(
        f"server + worker: {total:.0f} MiB = {total / BUDGET_MB:.2f}x the 1 GB budget, "
        f"{total / raw_mb:.2f}x the {raw_mb:.0f} MiB of raw frames"
    )
    print(
        f"other session's check_success: idle median {idle_ms:.1f} ms; during the recording median {busy_ms:.1f} ms "
        f"({busy_ms / idle_ms:.2f}x), worst {worst_ms:.1f} ms ({worst_ms / idle_ms:.1f}x idle) over {len(run['busy'])} calls"
    )
    path = save(
        "recording_memory",
        {
            "benchmark": "fake",
            "size": SIZE,
            "control_steps": steps,
            "frames": run["frames"],
            "recording_seconds": round(run["step"]["seconds"], 2),
            "peak_rss_mib": {k: round(v, 1) for k, v in peaks.items()} | {"ffmpeg": round(run["encoder_peak"], 1)},
            "server_plus_worker_mib": round(total, 1),
            "budget_ratio": round(total / BUDGET_MB, 3),
            "raw_frames_mib": round(raw_mb, 1),
            "other_session_latency_ms": {
                "idle_median": round(idle_ms, 2),
                "busy_median": round(busy_ms, 2),
                "busy_worst": round(worst_ms, 2),
                "worst_over_idle": round(worst_ms / idle_ms, 2),
                "calls": len(run["busy"]),
            },
        },
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
