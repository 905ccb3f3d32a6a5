"""Check an exported HDF5 demo the way a training pipeline would use it: its native actions, from its first state.

A fresh simulator worker is reset to the demo's seed (which sets what the physics state does not
hold: the goal, LIBERO's fixture placement), ``states[0]`` is restored, and ``actions`` run one
per control step. The report says where success first held and how far the replayed states
strayed from the recorded ones (0.0: bit for bit).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from faea.export.trace import TraceError
from faea.server import protocol
from faea.server.replay import SECONDS_PER_STEP, START_TIMEOUT_S
from faea.server.worker.handle import Worker, WorkerError


def demo_names(path: Path) -> list[str]:
    import h5py

    with h5py.File(path, "r") as f:
        return sorted(f["data"].keys(), key=lambda name: int(name.split("_")[-1]))


async def replay_demo(path: Path, demo: str = "demo_0") -> dict[str, Any]:
    """Replay one demo of an exported HDF5 file in a fresh simulator."""
    import h5py

    with h5py.File(path, "r") as f:
        faea = json.loads(f["data"].attrs["faea"])
        group = f["data"][demo]
        seed, limit = int(group.attrs["seed"]), int(group.attrs["max_episode_steps"])
        states, actions = np.asarray(group["states"]), np.asarray(group["actions"])
        # LIBERO's layout has no success column: its rewards are the benchmark's success (1 at the end).
        recorded_success = np.asarray(group["success" if "success" in group else "rewards"]).astype(bool)
    start = protocol.Start(faea["benchmark"], faea["task"], limit)
    try:
        worker = await Worker.start(start, START_TIMEOUT_S)
        try:
            await worker.call(protocol.Reset(seed), timeout=START_TIMEOUT_S)
            request = protocol.ReplayNative(states[0], actions, states)
            result: protocol.NativeReplayReply = await worker.call(
                request, timeout=60.0 + SECONDS_PER_STEP * len(actions)
            )
        finally:
            await worker.close()
    except WorkerError as exc:
        raise TraceError(f"{path} {demo}: could not be replayed: {exc}") from None
    hits = np.flatnonzero(recorded_success)
    return {
        "file": str(path),
        "demo": demo,
        "benchmark": faea["benchmark"],
        "task": faea["task"],
        "seed": seed,
        "steps": result.steps,
        "success": result.success_step is not None,
        "success_step": result.success_step,
        "recorded_success_step": int(hits[0]) + 1 if hits.size else None,
        "max_state_error": result.max_state_error,
    }
