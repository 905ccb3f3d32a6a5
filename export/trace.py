"""An episode re-run in a fresh simulator worker, every control step recorded (`server.tracing`).

The worker sends the steps in chunks; they are gathered here into one `EpisodeTrace` of arrays,
frame ``t`` holding the observation before control step ``t``, the actions sent at it, and the
reward and success after it. One episode is held in memory at a time: at 2 cameras of 128x128
that is about 100 KB a step, 50 MB for a 500-step LIBERO episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from faea.contract.errors import FaeaError
from faea.server import protocol
from faea.server.replay import SECONDS_PER_STEP, START_TIMEOUT_S, segments
from faea.server.worker.handle import Worker, WorkerError
from faea.server.worker.pool import WorkerSource

CHUNK_STEPS = 64  # control steps per worker reply: at 2 x 128x128 images, about 6 MB a reply
_AXES = {"_pos": ("x", "y", "z"), "_rpy": ("roll", "pitch", "yaw")}


class TraceError(FaeaError):
    """The episode could not be re-run, or it did not succeed when re-run (a failed try's: it did not
    end in the state the try ended in)."""


@dataclass
class EpisodeTrace:
    """One re-run episode. Lengths: T control steps; ``sim_states`` has T + 1 rows (the state after
    the last step too). Units: metres, degrees for the abstract orientation, the simulator's own
    for native actions."""

    run: Path
    episode: dict[str, Any]
    head: protocol.TraceHead
    state_names: list[str]
    state: np.ndarray  # (T, n) float64: the named privileged state, flattened (`state_names`)
    hand_pos: np.ndarray  # (T, 3)
    hand_quat: np.ndarray  # (T, 4) [w, x, y, z]
    gripper: np.ndarray  # (T,)
    images: dict[str, np.ndarray]  # camera -> (T, H, W, 3) uint8
    action: np.ndarray  # (T, 7) abstract: target xyz, roll pitch yaw, gripper
    native: np.ndarray  # (T, A)
    reward: np.ndarray | None  # (T,), None when the benchmark has no reward
    success: np.ndarray  # (T,) bool, after each step
    sim_states: list[Any] = field(default_factory=list)  # T + 1 entries, when recorded
    joint_action: np.ndarray | None = None  # (T, J): the steps as joint targets, where the adapter gives them
    proprio: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T, n): `Proprioceptive`, where given
    orientation_control: bool = False  # whether the arm's orientation is commanded (the action space says)

    @property
    def steps(self) -> int:
        return len(self.success)

    @property
    def success_step(self) -> int | None:
        hits = np.flatnonzero(self.success)
        return int(hits[0]) + 1 if hits.size else None


def state_layout(state: dict[str, Any]) -> list[tuple[str, list[str]]]:
    """Each state field with the names of its numbers (``cube_pos.x``, ``gripper_opening``)."""
    layout = []
    for name, value in state.items():
        size = np.asarray(value, dtype=np.float64).size
        if size == 1:
            layout.append((name, [name]))
            continue
        axes = next((a for suffix, a in _AXES.items() if name.endswith(suffix) and size == 3), None)
        layout.append((name, [f"{name}.{a}" for a in axes] if axes else [f"{name}.{i}" for i in range(size)]))
    return layout


def flatten_state(state: dict[str, Any], layout: list[tuple[str, list[str]]]) -> np.ndarray:
    """The state's numbers in the layout's order (booleans as 0/1); a field missing now reads NaN."""
    parts = []
    for name, names in layout:
        value = state.get(name)
        parts.append(np.full(len(names), np.nan) if value is None else np.asarray(value, dtype=np.float64).reshape(-1))
    return np.concatenate(parts) if parts else np.zeros(0)


def _gather(steps: list[protocol.TracedStep], final: protocol.Observation | None) -> dict[str, Any]:
    observations = [s.observation for s in steps]
    layout = state_layout(observations[0].state) if observations else []
    rewards = [s.reward for s in steps]
    cameras = list(observations[0].images) if observations else []
    gathered: dict[str, Any] = {
        "state_names": [n for _, names in layout for n in names],
        "state": np.array([flatten_state(o.state, layout) for o in observations]),
        "hand_pos": np.array([o.hand_pos for o in observations], dtype=np.float64),
        "hand_quat": np.array([o.hand_quat for o in observations], dtype=np.float64),
        "gripper": np.array([o.gripper for o in observations], dtype=np.float64),
        "images": {c: np.stack([o.images[c] for o in observations]).astype(np.uint8) for c in cameras},
        "action": np.array([s.action for s in steps], dtype=np.float64),
        "native": np.array([s.native for s in steps], dtype=np.float64),
        "reward": None if any(r is None for r in rewards) else np.array(rewards, dtype=np.float64),
        "success": np.array([s.success for s in steps], dtype=bool),
    }
    names = list(observations[0].proprio) if observations else []
    gathered["proprio"] = {n: np.array([o.proprio[n] for o in observations], dtype=np.float64) for n in names}
    joints = [s.joint_action for s in steps]
    gathered["joint_action"] = None if not joints or None in joints else np.array(joints, dtype=np.float64)
    if observations and observations[0].sim_state is not None and final is not None:
        gathered["sim_states"] = [o.sim_state for o in observations] + [final.sim_state]
    return gathered


async def trace_episode(
    run: Path,
    episode: dict[str, Any],
    *,
    cameras: tuple[str, ...] | None,
    size: tuple[int, int],
    restart: bool = False,
    sim_states: bool = False,
    quality: str = "benchmark",
    workers: WorkerSource | None = None,
    log: Any = None,
) -> EpisodeTrace:
    """Re-run `episode` in a fresh worker; raises `TraceError` when it fails or does not succeed.

    `cameras` None: `default_cameras`. `size`: (width, height) of every image; `quality`: their render
    quality (`Adapter.render`). `workers`: where the simulator comes from (a warm pool keeps its
    imports, and its scene for the same task, from one episode to the next; default: a fresh process).
    `log`: a file for what a fresh process prints (default: our stderr)."""
    run_segments = segments(episode)
    start = protocol.Start(episode["benchmark"], episode["task"], episode.get("max_episode_steps"))
    steps: list[protocol.TracedStep] = []
    final, digest = None, ""
    source = workers
    try:
        worker = await (
            Worker.start(start, START_TIMEOUT_S, log=log) if source is None else source.acquire(start, START_TIMEOUT_S)
        )
        try:
            assert worker.info is not None
            orientation = worker.info.action_spec.orientation_control
            chosen = cameras if cameras is not None else default_cameras(episode["benchmark"], worker.info.cameras)
            request = protocol.TraceStart(
                int(episode["seed"]), run_segments, chosen, *size, restart, sim_states, quality=quality
            )
            head: protocol.TraceHead = await worker.call(request, timeout=START_TIMEOUT_S)
            while final is None:
                chunk: protocol.TraceChunk = await worker.call(
                    protocol.TraceNext(CHUNK_STEPS), timeout=60.0 + SECONDS_PER_STEP * CHUNK_STEPS
                )
                steps += chunk.steps
                final, digest = chunk.final, chunk.state_digest
        finally:
            await (worker.close() if source is None else source.release(worker))
    except WorkerError as exc:
        raise TraceError(f"{run}: the episode could not be re-run: {exc}") from None
    trace = EpisodeTrace(
        run=Path(run), episode=episode, head=head, orientation_control=orientation, **_gather(steps, final)
    )
    if episode.get("outcome", "success") != "success":  # a failed try (`faea export --include-failures`)
        if digest != episode.get("final_state_digest"):
            raise TraceError(
                f"{run}: re-run in a fresh simulator, try {episode['try']} did not end in its recorded state"
            )
        return trace
    if trace.success_step is None:
        raise TraceError(f"{run}: re-run in a fresh simulator, the episode did not succeed ({trace.steps} steps)")
    return trace


# Per benchmark: the scene camera, then the wrist camera (or, without one, a second view), each the
# first of its candidates that the simulator has.
_CAMERAS = {
    "libero": (("agentview",), ("robot0_eye_in_hand",)),
    "robosuite": (("agentview", "frontview"), ("robot0_eye_in_hand",)),
    "metaworld": (("corner",), ("gripperPOV",)),
    "maniskill": (("render_camera",), ("hand_camera", "base_camera")),
}


def default_cameras(benchmark: str, available: tuple[str, ...]) -> tuple[str, ...]:
    """A scene camera and a wrist camera where the simulator has them (LeRobot's LIBERO pair)."""
    chosen = []
    for candidates in _CAMERAS.get(benchmark, ()):
        found = next((c for c in candidates if c in available), None)
        if found is not None:
            chosen.append(found)
    return tuple(chosen) or available[:1]
