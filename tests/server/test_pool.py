"""Warm simulator workers: handed from session to session with no state leaking, never when broken.

The leak test is bit for bit: every reply of a warm worker that served other sessions (other seeds,
another task, a recording left running) is compared, pickled, with a cold worker's.
"""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path

import anyio
import pytest

from faea.adapters.driver import Segment
from faea.contract.segment import Segment as Move
from faea.launcher.run import RunRequest, run_task
from faea.server import protocol
from faea.server.replay import replay
from faea.server.session.episode import load_episode
from faea.server.session.session import ServerConfig, SessionError, SimSession
from faea.server.worker import pool as pool_module
from faea.server.worker.handle import Worker, WorkerCrashed
from faea.server.worker.pool import WorkerPool
from tests.conftest import skip_unless_installed
from tests.server.video_probe import probe

pytestmark = pytest.mark.anyio
TIMEOUT = 120.0


def _an_object(state: dict) -> tuple[float, float, float] | None:
    """The position of the first object the state names (not the hand, not a goal)."""
    for key, value in state.items():
        if key.endswith("_pos") and key != "hand_pos" and "goal" not in key and isinstance(value, list):
            return tuple(value)  # type: ignore[return-value]
    return None


async def trajectory(worker: Worker, seed: int) -> list[bytes]:
    """A short episode from a reset that touches the scene: down onto an object, close, lift; the
    pickled replies (states, raw distances, a camera image). Contacts are where a simulator that
    keeps hidden state across resets (solver caches) parts from a new one."""
    assert worker.info is not None
    reset = await worker.call(protocol.Reset(seed), timeout=TIMEOUT)
    hand = reset.state["hand_pos"]
    thing = _an_object(reset.state) or (hand[0] + 0.05, hand[1], hand[2] - 0.04)
    moves = [
        (Segment(target=[hand[0] + 0.05, hand[1], hand[2] - 0.04], gripper=-1.0, max_steps=12),),
        (Segment(target=[thing[0], thing[1], thing[2] + 0.01], gripper=-1.0, max_steps=30),),
        (
            Segment(target=[thing[0], thing[1], thing[2]], gripper=1.0, max_steps=10),
            Segment(target=list(hand), gripper=1.0, max_steps=10),
        ),
    ]
    replies = [reset]
    for segments in moves:
        replies.append(await worker.call(protocol.Step(segments, reach_radius=2.0, steps_left=100), timeout=TIMEOUT))
    replies.append(await worker.call(protocol.Render(worker.info.cameras[0], 64, 48), timeout=TIMEOUT))
    replies.append(await worker.call(protocol.CheckSuccess(), timeout=TIMEOUT))
    return [pickle.dumps(reply) for reply in replies]


@pytest.mark.parametrize(
    ("benchmark", "task_a", "task_b"),
    [("fake", "pick-place", "reach"), ("metaworld", "pick-place-v3", "drawer-open-v3")],
)
async def test_a_warm_worker_leaks_nothing_into_the_next_session(benchmark, task_a, task_b, tmp_path: Path):
    start_a, start_b = protocol.Start(benchmark, task_a), protocol.Start(benchmark, task_b)
    cold = await Worker.start(start_a, TIMEOUT)
    try:
        expected = await trajectory(cold, seed=0)
    finally:
        await cold.close()

    warm = await Worker.start(start_a, TIMEOUT)
    try:
        await trajectory(warm, seed=7)  # another session of A, another seed, left mid-recording
        film = tmp_path / "left-running.mp4"
        await warm.call(protocol.StartRecording(str(film), warm.info.cameras[0], 32, 32, 1, 10.0, 100), timeout=TIMEOUT)
        assert (await warm.restart(start_b, TIMEOUT)).reused is False  # task B: rebuilt in the warm process
        await trajectory(warm, seed=1)
        again = await warm.restart(start_a, TIMEOUT)
        assert again.reused is False, "A was closed when B was built"
        assert await trajectory(warm, seed=0) == expected
        reused = await warm.restart(start_a, TIMEOUT)
        assert reused.reused is True and reused.pid == again.pid
        await trajectory(warm, seed=3)
        assert (await warm.restart(start_a, TIMEOUT)).reused is True
        assert await trajectory(warm, seed=0) == expected, "a reset simulator must replay a cold one exactly"
    finally:
        await warm.close()
    assert probe(film)["codec"] == "h264", "the handoff finished the recording it found running"


SAME_TASK = [
    ("libero", "libero_goal/0"),
    ("robosuite", "NutAssembly"),
    ("maniskill", "StackPyramid-v1"),
    ("maniskill", "PlugCharger-v1"),
]
TESTED = {"fake", "metaworld"} | {benchmark for benchmark, _ in SAME_TASK}


@pytest.mark.parametrize(("benchmark", "task"), SAME_TASK)
async def test_a_reset_simulator_equals_a_new_one(benchmark: str, task: str):
    """The claim `clean_reset` makes, on the heavier simulators: a warm worker resets, never rebuilds."""
    start = protocol.Start(benchmark, task)
    try:
        cold = await Worker.start(start, 600)
    except WorkerCrashed as exc:
        skip_unless_installed(f"{benchmark} cannot run here: {exc}")
    try:
        expected = await trajectory(cold, seed=0)
        # The seeds reset takes, as the Gymnasium env's unseeded resets draw them: LIBERO's 50 init states.
        assert cold.info is not None and cold.info.scene_count == (50 if benchmark == "libero" else None)
    finally:
        await cold.close()
    warm = await Worker.start(start, 600)
    try:
        await trajectory(warm, seed=3)
        assert (await warm.restart(start, 600)).reused is True
        await trajectory(warm, seed=1)
        assert await trajectory(warm, seed=0) == expected
    finally:
        await warm.close()


def test_every_clean_reset_claim_is_tested():
    from faea.adapters.fake import FakeAdapter
    from faea.adapters.libero import LiberoAdapter
    from faea.adapters.maniskill import ManiSkillAdapter
    from faea.adapters.metaworld import MetaWorldAdapter
    from faea.adapters.registry import benchmark_names
    from faea.adapters.robosuite_suite import RobosuiteAdapter

    adapters = {"fake": FakeAdapter, "metaworld": MetaWorldAdapter, "libero": LiberoAdapter}
    adapters |= {"robosuite": RobosuiteAdapter, "maniskill": ManiSkillAdapter}
    assert set(adapters) == set(benchmark_names()), "a new adapter must say whether its reset is clean"
    assert {name for name, adapter in adapters.items() if adapter.clean_reset} <= TESTED


async def test_a_spoiled_simulator_is_rebuilt_not_handed_on():
    worker = await Worker.start(protocol.Start("fake", "unstable"), TIMEOUT)
    try:
        await worker.call(protocol.Reset(0), timeout=TIMEOUT)
        with pytest.raises(Exception, match="physics diverged"):
            await worker.call(
                protocol.Step((Segment(target=[0, 0, 0.1], gripper=0.0, max_steps=5),), 100, 2.0), timeout=TIMEOUT
            )
        assert worker.reusable, "the process lives and is in step"
        assert (await worker.restart(protocol.Start("fake", "unstable"), TIMEOUT)).reused is False
    finally:
        await worker.close()


async def test_a_worker_is_reset_only_for_the_same_settings_and_forgets_its_session():
    """Every Start field but the log and the limit must match (latency, safety, observation...), and
    what the last session left in the simulation (its latency history, its trace) is dropped."""
    from faea.adapters.safety import SafetyLimits

    delayed = protocol.Start("fake", "reach", latency=3)
    worker = await Worker.start(delayed, TIMEOUT)
    try:
        reset = await worker.call(protocol.Reset(0), timeout=TIMEOUT)
        hand = reset.state["hand_pos"]
        await worker.call(
            protocol.Step((Segment(target=[hand[0] + 0.05, *hand[1:]], gripper=0.0, max_steps=6),), 100, 2.0),
            timeout=TIMEOUT,
        )
        assert (await worker.call(protocol.Observe(), timeout=TIMEOUT)).delayed is not None
        logged = protocol.Start("fake", "reach", latency=3, log_path=os.devnull)
        assert (await worker.restart(logged, TIMEOUT)).reused is True, "a log of its own is no new setting"
        assert (await worker.call(protocol.Observe(), timeout=TIMEOUT)).delayed is None, "the history was kept"
        with pytest.raises(Exception, match="without a running trace"):  # nor a trace of the last session
            await worker.call(protocol.TraceNext(10), timeout=TIMEOUT)
        await worker.restart(delayed, TIMEOUT)  # the failed request spoiled it: rebuilt here
        others = [
            protocol.Start("fake", "reach"),
            protocol.Start("fake", "reach", safety=SafetyLimits(speed=5.0)),
            protocol.Start("fake", "reach", latency=2),
        ]
        for start in others:
            assert (await worker.restart(start, TIMEOUT)).reused is False, start
        assert (await worker.restart(others[-1], TIMEOUT)).reused is True
    finally:
        await worker.close()


async def test_sessions_share_one_warm_process_and_each_gets_its_own_log(tmp_path: Path):
    pool = WorkerPool(1)
    config = ServerConfig(benchmark="fake", task="reach", out_root=tmp_path)
    try:
        pids, logs = [], []
        for name in ("first", "second"):
            session = SimSession(config, name, tmp_path / name, workers=pool)
            await session.reset(None, None)
            pids.append(session.info.pid)
            logs.append(os.readlink(f"/proc/{session.info.pid}/fd/2"))
            await session.close()
        assert pids[0] == pids[1] and len(pool.workers) == 1 and pool.reused == 1
        assert logs == [str(tmp_path / "first" / "worker.log"), str(tmp_path / "second" / "worker.log")]
    finally:
        await pool.close()
    assert not pool.workers[0].alive


async def test_a_crashed_or_cut_off_worker_is_never_handed_on(tmp_path: Path):
    pool = WorkerPool(2)
    try:
        session = SimSession(ServerConfig(benchmark="fake", task="crash"), "crash", tmp_path / "crash", workers=pool)
        await session.reset(None, None)
        with pytest.raises(SessionError, match="SIGSEGV"):
            await session.step([Move(target=[0.2, 0.2, 0.1], gripper=0.0, max_steps=5)])
        await session.close()
        assert pool.idle_pids == [] and not pool.workers[0].alive

        hung = await pool.acquire(protocol.Start("fake", "hang"), TIMEOUT)
        await hung.call(protocol.Reset(0), timeout=TIMEOUT)
        with anyio.move_on_after(1.0):  # the caller gives up mid-call: the reply may still come
            await hung.call(
                protocol.Step((Segment(target=[0, 0, 0.1], gripper=0.0, max_steps=5),), 100, 2.0), timeout=TIMEOUT
            )
        assert not hung.reusable
        await pool.release(hung)
        assert pool.idle_pids == [] and not hung.alive
    finally:
        await pool.close()


async def test_a_pool_never_holds_more_processes_than_its_size():
    pool = WorkerPool(1)
    try:
        both = [await pool.acquire(protocol.Start("fake", task), TIMEOUT) for task in ("reach", "pick-place")]
        for worker in both:
            await pool.release(worker)
        assert len(pool.idle_pids) == 1 and sum(w.alive for w in pool.workers) == 1
    finally:
        await pool.close()


async def test_a_worker_that_built_many_simulators_is_retired(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(pool_module, "MAX_BUILDS", 2)
    pool = WorkerPool(1)
    try:
        first = await pool.acquire(protocol.Start("fake", "reach"), TIMEOUT)
        await pool.release(first)
        again = await pool.acquire(protocol.Start("fake", "pick-place"), TIMEOUT)  # its second build
        assert again is first and again.info.builds == 2
        await pool.release(again)
        assert pool.idle_pids == [] and not first.alive
        fresh = await pool.acquire(protocol.Start("fake", "reach"), TIMEOUT)
        assert fresh is not first and fresh.info.builds == 1
        await pool.release(fresh)
    finally:
        await pool.close()


async def test_a_run_on_warm_workers_matches_a_cold_run(tmp_path: Path):
    pool = WorkerPool(1)
    request = RunRequest("metaworld", "reach-v3", seed=2, agent="scripted")
    try:
        await run_task(RunRequest("metaworld", "reach-v3", seed=0, agent="scripted"), tmp_path / "before", workers=pool)
        warm = await run_task(request, tmp_path / "warm", on_notice=lambda _: None, workers=pool)
    finally:
        await pool.close()
    cold = await run_task(request, tmp_path / "cold", on_notice=lambda _: None)
    assert len(pool.workers) == 1 and pool.handoffs == 3 and pool.reused == 3
    assert warm["success"] and warm["replay_success"]
    same = ("episode_digest", "steps", "num_tries", "tool_calls", "server_tool_calls", "replay_success", "success")
    assert {k: warm[k] for k in same} == {k: cold[k] for k in same}
    for name in ("episode.json", "tool_calls.jsonl"):
        assert (tmp_path / "warm" / name).exists()
    episode = load_episode(tmp_path / "warm" / "episode.json")
    cold_episode = json.loads((tmp_path / "cold" / "episode.json").read_text())
    recorded = ("benchmark", "task", "seed", "steps", "settle_steps", "actions", "actions_digest")
    assert {k: episode.get(k) for k in recorded} == {k: cold_episode.get(k) for k in recorded}
    assert (await replay(episode))["success"], "a cold replay confirms the warm run"


async def test_a_goal_without_a_skill_is_named_on_warm_workers_too(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """The in-process server's client raises what the strategy raised, not the task group around it."""
    from faea.skills import NoSkillError, agent

    class NoPlan:  # as a goal strategy does when the reset's goal has a predicate it has no skill for
        def start(self, opening: dict, attempt: int, previous: object) -> None:
            raise NoSkillError("no scripted skill for the goal ['Stack', 'a', 'b']; set ANTHROPIC_API_KEY")

    monkeypatch.setattr(agent, "strategy_for", lambda benchmark, task: NoPlan())
    pool = WorkerPool(1)
    folder = tmp_path / "run"
    try:
        with pytest.raises(NoSkillError, match=r"no scripted skill for the goal \['Stack'"):
            await run_task(
                RunRequest("fake", "reach", agent="scripted"), folder, on_notice=lambda _: None, workers=pool
            )
        assert len(pool.idle_pids) == 1, "the session handed its worker back"
    finally:
        await pool.close()
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["stop_reason"].startswith("error: NoSkillError: no scripted skill for the goal") and not meta["success"]
