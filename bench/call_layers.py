"""Where a `step` call's time goes inside the server, layer by layer, measured in one run.

One MetaWorld task, a 20-step segment per call. Each layer runs on its own simulator, and the layers
take turns with 20 direct adapter steps in this process (the baseline), so all see the same load:

* ``child``: the child's own handling of a `Step` (`Simulation.handle`), in this process;
* ``waited``: the same, after this process slept as long as the direct steps took, as a simulator
  process waits for each call: what the wait costs the next call's computing;
* ``worker``: the same request to a real simulator process (`Worker.call`): adds the process boundary;
* ``session``: `SimSession.step`: adds the session (checks, the try's bookkeeping, its episode file);
* ``logged``: `session.step` and `record_call` (the call log line and meta.json): the server's whole
  share of a call, what `bench/stdio_overhead.py` reads from the call log, and more;

and, from one more session's timings, the two file writes every call makes (the try's episode and
meta.json); and the process boundary's floor with no faea code in it: one byte to a process that has
been idle as long as a call's wait, a busy wait there as long as the direct steps, and the byte back.
The MCP stdio transport on top is `bench/stdio_overhead.py`'s to measure.

    python bench/call_layers.py [--task pick-place-v3] [--repeats 200]
"""

from __future__ import annotations

import argparse
import secrets
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import median_ms, save

from faea.adapters.base import Action
from faea.adapters.registry import get_benchmark
from faea.contract.segment import Segment
from faea.server import protocol
from faea.server.child.simulation import Simulation
from faea.server.session.session import ServerConfig, SimSession
from faea.server.worker.handle import Worker

STEPS = 20
RESET_EVERY = 10  # calls: 10 x 20 steps stay inside MetaWorld's 500-step episode
LAYERS = ("child", "waited", "worker", "session", "logged")


def _target(i: int, hand: Any) -> list[float]:
    offset = 0.05 if i % 2 else -0.05
    return [float(hand[0]) + offset, float(hand[1]), float(hand[2])]


def _step_request(target: list[float]) -> protocol.Step:
    return protocol.Step((Segment(target=target, gripper=-1.0, max_steps=STEPS),), steps_left=STEPS)


class Layers:
    """One simulator per layer, each called as its layer is, with the hand moved back and forth."""

    def __init__(self, task: str, out: Path) -> None:
        self.task, self.out = task, out
        self.direct = get_benchmark("metaworld").make(task)
        self.child = Simulation.start(protocol.Start("metaworld", task, None))
        self.waited = Simulation.start(protocol.Start("metaworld", task, None))
        self.idle_s = 0.0  # how long the last direct segment took: the wait before a `waited` call
        self.worker: Worker | None = None
        self.sessions: dict[str, SimSession] = {}
        self.hands: dict[str, Any] = {}
        self.direct_steps = 0

    async def open(self) -> None:
        self.worker = await Worker.start(protocol.Start("metaworld", self.task, None), timeout=300)
        for layer in ("session", "logged"):
            config = ServerConfig("metaworld", self.task, out_root=self.out, agent="bench")
            self.sessions[layer] = SimSession(config, secrets.token_urlsafe(16), self.out / layer)

    async def reset(self) -> None:
        self.hands["child"] = self.child.handle(protocol.Reset(0)).state["hand_pos"]
        self.hands["waited"] = self.waited.handle(protocol.Reset(0)).state["hand_pos"]
        assert self.worker is not None
        self.hands["worker"] = (await self.worker.call(protocol.Reset(0), timeout=60)).state["hand_pos"]
        for layer, session in self.sessions.items():
            self.hands[layer] = (await session.reset(None, None)).state["hand_pos"]

    def run_direct(self, i: int) -> float:
        if self.direct_steps + STEPS > RESET_EVERY * STEPS:  # it runs a segment beside every layer's
            self.direct.reset(0)
            self.direct_steps = 0
        self.direct_steps += STEPS
        target = _target(i, self.direct.hand_position())
        started = time.perf_counter()
        for _ in range(STEPS):
            self.direct.apply(Action(tuple(target), -1.0))
        self.direct.state()  # every layer returns the state too
        self.idle_s = time.perf_counter() - started
        return self.idle_s

    async def run(self, layer: str, i: int) -> float:
        target = _target(i, self.hands[layer])
        if layer == "waited":
            time.sleep(self.idle_s)
        started = time.perf_counter()
        if layer in ("child", "waited"):
            simulation = self.child if layer == "child" else self.waited
            state = simulation.handle(_step_request(target)).state
        elif layer == "worker":
            assert self.worker is not None
            state = (await self.worker.call(_step_request(target), timeout=60)).state
        else:
            session = self.sessions[layer]
            result = await session.step([Segment(target=target, gripper=-1.0, max_steps=STEPS)])
            if layer == "logged":
                session.record_call("step", {"target": target}, "{}", time.perf_counter() - started, None)
            state = result.state
        elapsed = time.perf_counter() - started
        self.hands[layer] = state["hand_pos"]
        return elapsed

    async def close(self) -> None:
        for session in self.sessions.values():
            await session.close()
        if self.worker is not None:
            await self.worker.close()
        self.child.close()
        self.waited.close()
        self.direct.close()


# The echoing process of `_boundary_floor`: each byte it gets comes back after `work_s` of busy work.
ECHO = """
import socket, sys, time
sock, work_s = socket.socket(fileno=int(sys.argv[1])), float(sys.argv[2])
while sock.recv(1):
    began = time.perf_counter()
    while time.perf_counter() - began < work_s:
        pass
    sock.sendall(b"x")
"""


def _boundary_floor(repeats: int, work_s: float) -> float:
    """The ms a round trip to another process takes over its `work_s` of work, each after `work_s` idle
    (as an agent's call finds its simulator): the two wake-ups of idle processes, and nothing of faea's."""
    ours, theirs = socket.socketpair()
    echo = subprocess.Popen([sys.executable, "-c", ECHO, str(theirs.fileno()), str(work_s)], pass_fds=[theirs.fileno()])
    theirs.close()
    added = []
    try:
        for _ in range(repeats):
            time.sleep(work_s)
            started = time.perf_counter()
            ours.sendall(b"x")
            ours.recv(1)
            added.append(time.perf_counter() - started - work_s)
    finally:
        ours.close()
        echo.wait(10)
    return median_ms(added)


def _writes(out: Path, calls: int) -> dict[str, float]:
    """The two atomic writes of a call, timed on the files one of the sessions wrote (same disk), as the
    session writes them (the replaced version freed off the call's path)."""
    from faea.server.atomic import settle_replaced, write_text

    samples: dict[str, list[float]] = {"try_episode": [], "meta": []}
    episode = next((out / "logged").glob("episodes/try-*.json"))
    meta = out / "logged" / "meta.json"
    for name, path in (("try_episode", episode), ("meta", meta)):
        text = path.read_text()
        for _ in range(calls):
            started = time.perf_counter()
            write_text(path, text, free_replaced_later=True)
            samples[name].append(time.perf_counter() - started)
    settle_replaced()
    return {name: median_ms(values) for name, values in samples.items()}


async def measure(task: str, repeats: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch)
        layers = Layers(task, out)
        await layers.open()
        direct: list[float] = []
        times: dict[str, list[float]] = {layer: [] for layer in LAYERS}
        try:
            for i in range(repeats):
                if i % RESET_EVERY == 0:
                    await layers.reset()
                for layer in LAYERS:  # each layer beside a direct segment of its own
                    direct.append(layers.run_direct(i))
                    times[layer].append(await layers.run(layer, i))
            writes = _writes(out, repeats)
        finally:
            await layers.close()
    base = statistics.median(direct)
    floor = _boundary_floor(repeats, base)
    return {
        "task": task,
        "repeats": repeats,
        "direct_20_steps_median_ms": median_ms(direct),
        **{f"{layer}_median_ms": median_ms(times[layer]) for layer in LAYERS},
        **{f"{layer}_ratio": round(statistics.median(times[layer]) / base, 3) for layer in LAYERS},
        "write_median_ms": writes,
        "boundary_floor_ms": floor,
        "boundary_floor_ratio": round(1 + floor / (base * 1000), 3),
    }


def report(summary: dict[str, Any]) -> str:
    base = summary["direct_20_steps_median_ms"]
    lines = [f"{STEPS} direct adapter steps: {base} ms (median of {summary['repeats'] * len(LAYERS)})"]
    previous = base
    for layer in LAYERS:
        ms = summary[f"{layer}_median_ms"]
        lines.append(
            f"  {layer:8s} {ms:8.3f} ms  ratio {summary[f'{layer}_ratio']:.3f}  (+{ms - previous:.3f} ms on the layer below)"
        )
        previous = ms
    writes = summary["write_median_ms"]
    lines.append(f"  of which file writes: try episode {writes['try_episode']} ms, meta.json {writes['meta']} ms")
    lines.append(
        f"the process boundary's floor (a byte to an idle process, {base} ms of busy work there, and back): "
        f"+{summary['boundary_floor_ms']} ms, ratio {summary['boundary_floor_ratio']:.3f}"
    )
    return "\n".join(lines)


async def main(task: str, repeats: int) -> dict[str, Any]:
    summary = await measure(task, repeats)
    print(report(summary))
    save("call_layers", summary)
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="pick-place-v3")
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    anyio.run(main, args.task, args.repeats)
