"""`faea eval`: a policy over `faea/Sim-v0` on tasks x seeds, written as a batch.

Each task x seed is one rollout into its own task folder, laid out as a batch's
(``<out>/<benchmark>/<task>/seed-<S>/``, docs/layouts.md): ``meta.json`` (``agent: policy``, the
policy's name as ``model``), ``server/`` (the env's session folder: its tool-call log, meta.json and
the episode when it succeeded), ``tool_calls.jsonl`` (a copy), and, for a success, ``episode.json``
and ``video.mp4`` from the replay that verifies it. Success is what the batch's is: the benchmark's
own check during the rollout *and* a replay of the episode in a fresh simulator (`run.verify`).
Selection, resume, Ctrl-C, the manifest and the report are the batch's (`faea.launcher.batch`), so
`faea report`, `faea audit`, `faea replay`, `faea view` and `faea report A B` read an evaluation as
they read a batch.

A rollout runs the real Gymnasium env in a thread of its own (the policy is called there), while the
env's session runs in the batch's event loop on its warm simulator workers (`EvalEngine`), so
`--parallel N` keeps N rollouts and N simulators going. `--engine ray` runs each rollout as a Ray task
(`rollout_on_node`), with the policy loaded once per Ray worker process.
"""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import anyio
import anyio.abc
from anyio.from_thread import BlockingPortal

from faea.launcher.policies import PolicyError, PolicySource, load_policy, to_env_action
from faea.launcher.run import audit_summary, describe_error, verify
from faea.server.files import now, read_json_object, write_json
from faea.server.worker.pool import WorkerPool, WorkerSource

AGENT = "policy"


@dataclass(frozen=True)
class EvalRequest:
    """One rollout: `policy` (its spec: ``module:function`` or a LeRobot folder) on a task and seed."""

    benchmark: str
    task: str
    seed: int = 0
    policy: str = ""
    max_episode_steps: int | None = None
    video: bool = True  # film the replay of a success (video.mp4), as a batch does
    cameras: tuple[str, ...] = ()  # images in the observation (a LeRobot policy's own, when not given)
    image_size: tuple[int, int] | None = None  # (width, height); default: the policy's, else the env's 128x128


class Interrupted(Exception):
    """The rollout was asked to stop (Ctrl-C) between two steps."""


def _initial_meta(request: EvalRequest, source: PolicySource) -> dict[str, Any]:
    return {
        "benchmark": request.benchmark,
        "task": request.task,
        "seed": request.seed,
        "agent": AGENT,
        "model": source.name,  # what the report's "model" column and `faea report A B` show
        "policy": source.name,
        "policy_kind": source.kind,
        "prompt": None,
        "max_episode_steps": request.max_episode_steps,
        "limits": {"max_episode_steps": request.max_episode_steps},
        "finished": False,
        "started_at": now(),
    }


def roll_out(
    request: EvalRequest,
    server_dir: Path,
    source: PolicySource,
    workers: WorkerSource,
    portal: BlockingPortal,
    stop: threading.Event,
) -> dict[str, Any]:
    """One episode of the policy in the env (in this thread; the session in `portal`'s loop)."""
    from faea.gym import FaeaSimEnv

    cameras, size = views_of(request, source)
    try:
        env = FaeaSimEnv(
            request.benchmark,
            request.task,
            seed=request.seed,
            cameras=cameras,
            image_size=size,
            out=server_dir.parent,
            max_episode_steps=request.max_episode_steps,
            session_dir=server_dir,
            portal=portal,
            workers=workers,
        )
    except ValueError as exc:  # a camera this task has not
        raise PolicyError(f"{source.name} looks through {', '.join(cameras)}, and {exc}") from None
    try:
        source.check(env.state_fields, env.action_names)
        policy = source.acquire()
        try:
            policy.reset()
            observation, _ = env.reset(seed=request.seed)
            steps, terminated, truncated = 0, False, False
            while not (terminated or truncated):  # the env's episode limit ends every rollout
                if stop.is_set():
                    raise Interrupted("stopped between two steps")
                action = to_env_action(policy(observation), env.action_names, source.name)
                observation, _, terminated, truncated, _ = env.step(action)
                steps += 1
            return {"stop_reason": "solved" if terminated else "episode_limit", "rollout_steps": steps}
        finally:
            source.release(policy)
    finally:
        env.close()


def views_of(request: EvalRequest, source: PolicySource) -> tuple[tuple[str, ...], tuple[int, int]]:
    """The cameras and image size the env renders: the policy's own (a LeRobot policy's inputs), which
    `--cameras` and `--image-size` may only repeat, else those options, else none at 128x128."""
    own = source.views()
    for option, given, needed in (
        ("--cameras", request.cameras, own.cameras),
        ("--image-size", request.image_size, own.size),
    ):
        if needed and given and tuple(given) != tuple(needed):
            raise PolicyError(f"{source.name} looks at {needed}, not {option} {given}: leave {option} out")
    return request.cameras or own.cameras, request.image_size or own.size or (128, 128)


async def in_thread(work: Callable[[threading.Event], Any]) -> Any:
    """`work(stop)` in a worker thread; cancelled (Ctrl-C), it is told to stop and awaited, so that
    nothing it writes is cut off."""
    stop, finished = threading.Event(), threading.Event()
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = work(stop)
        except BaseException as exc:  # handed to the awaiting task
            box["error"] = exc
        finally:
            finished.set()

    try:
        await anyio.to_thread.run_sync(run, abandon_on_cancel=True)
    except anyio.get_cancelled_exc_class():
        stop.set()
        with anyio.CancelScope(shield=True):
            while not finished.is_set():
                await anyio.sleep(0.05)
        raise
    if "error" in box:
        raise box["error"]
    return box["value"]


async def _host_portal(closing: anyio.Event, *, task_status: anyio.abc.TaskStatus[BlockingPortal]) -> None:
    with anyio.CancelScope(shield=True):
        async with BlockingPortal() as portal:
            task_status.started(portal)
            await closing.wait()


@asynccontextmanager
async def session_portal() -> AsyncIterator[BlockingPortal]:
    """The portal through which rollout threads reach their env sessions in this event loop, out of
    reach of the caller's cancellation (Ctrl-C): a rollout stops between two steps (`in_thread`), and
    the session calls that stop it (the last step, the env's close) must still run to their end."""
    closing = anyio.Event()
    async with anyio.create_task_group() as group:
        portal = await group.start(_host_portal, closing)
        try:
            yield portal
        finally:
            closing.set()


async def run_rollout(
    request: EvalRequest, folder: Path, source: PolicySource, workers: WorkerSource, portal: BlockingPortal
) -> dict[str, Any]:
    """One rollout into `folder` (empty or new), verified like a batch's run; returns its meta."""
    folder.mkdir(parents=True, exist_ok=True)
    meta = _initial_meta(request, source)
    write_json(folder / "meta.json", meta)
    server_dir = folder / "server"
    wall = time.perf_counter()
    try:
        outcome = await in_thread(lambda stop: roll_out(request, server_dir, source, workers, portal, stop))
    except BaseException as exc:  # the policy or the simulator failed, or Ctrl-C: say so, keep what exists
        interrupted = isinstance(exc, KeyboardInterrupt | Interrupted | anyio.get_cancelled_exc_class())
        meta.update(stop_reason="interrupted" if interrupted else f"error: {describe_error(exc)}")
        outcome = {}
        if interrupted:
            meta["wall_s"] = round(time.perf_counter() - wall, 2)
            with anyio.CancelScope(shield=True):
                meta.update(await verify(folder, server_dir, video=False, workers=workers))
            write_json(folder / "meta.json", meta)
            raise
    meta.update(outcome)
    meta["wall_s"] = round(time.perf_counter() - wall, 2)
    meta.update(await verify(folder, server_dir, video=request.video, workers=workers))
    if (server_dir / "tool_calls.jsonl").exists():
        shutil.copyfile(server_dir / "tool_calls.jsonl", folder / "tool_calls.jsonl")
        meta["tool_calls"] = read_json_object(server_dir / "meta.json").get("tool_calls")
    write_json(folder / "meta.json", meta)
    meta["audit"] = audit_summary(folder)
    meta["finished"] = True
    meta["finished_at"] = now()
    write_json(folder / "meta.json", meta)
    return meta


class EvalEngine:
    """Rollouts here, `parallel` at a time, on warm simulator workers (one `WorkerPool` for the
    evaluation, as `faea batch`'s local engine keeps); the env sessions run in this event loop."""

    name = "local"

    def __init__(self, parallel: int, source: PolicySource) -> None:
        self.capacity = max(1, parallel)
        self.source = source
        self.pool: WorkerPool | None = None
        self.portal: BlockingPortal | None = None
        self._portal_context: AbstractAsyncContextManager[BlockingPortal] | None = None

    async def __aenter__(self) -> EvalEngine:
        await anyio.to_thread.run_sync(self.source.start)  # a broken policy stops here, before any rollout
        self.pool = WorkerPool(self.capacity)
        self._portal_context = session_portal()
        self.portal = await self._portal_context.__aenter__()
        return self

    async def __aexit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            if self._portal_context is not None:
                await self._portal_context.__aexit__(kind, exc, tb)
            if self.pool is not None:
                await self.pool.close()
        finally:
            await anyio.to_thread.run_sync(self.source.close)

    async def run(self, request: EvalRequest, folder: Path) -> dict[str, Any]:
        assert self.pool is not None and self.portal is not None, "enter the engine first"
        return await run_rollout(request, folder, self.source, self.pool, self.portal)


# --- on a Ray node (`faea.launcher.engines.ray_engine`: the job of `RayEngine(job=rollout_on_node)`) ----

_SOURCES: dict[str, PolicySource] = {}


async def rollout_on_node(request: EvalRequest, folder: Path, workers: WorkerSource) -> dict[str, Any]:
    """One rollout in a Ray worker process, its policy loaded once per process."""
    source = _SOURCES.get(request.policy)
    if source is None:
        source = _SOURCES[request.policy] = load_policy(request.policy)
        await anyio.to_thread.run_sync(source.start)
    async with session_portal() as portal:
        return await run_rollout(request, folder, source, workers, portal)
