"""A simulator that segfaults, hangs or diverges costs the try, never the session."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import call_error, call_ok, session_dir

pytestmark = pytest.mark.anyio


async def _step_into_fault(client) -> str:
    await call_ok(client, "reset")
    await call_ok(client, "step", target=[0, 0, 0.1], gripper=0, max_steps=2)
    return await call_error(client, "step", target=[0, 0, 0.1], gripper=0)


async def test_segfault_becomes_a_tool_error_and_reset_recovers(client_factory, tmp_path: Path):
    async with client_factory(task="crash") as client:
        message = await _step_into_fault(client)
        assert "killed by SIGSEGV" in message and "Call reset" in message
        assert "call reset" in await call_error(client, "get_obs")
        opening = await call_ok(client, "reset")
        assert opening["try"] == 2
        assert (await call_ok(client, "step", target=[0, 0, 0.1], gripper=0))["steps"] == 1
    meta = json.loads((session_dir(tmp_path) / "meta.json").read_text())
    assert meta["simulator_crashes"] == 1 and meta["num_tries"] == 2


async def test_hang_is_stopped_after_the_timeout(client_factory):
    async with client_factory(task="hang", step_timeout=2.0) as client:
        message = await _step_into_fault(client)
        assert "did not answer within 2 s" in message
        assert (await call_ok(client, "reset"))["try"] == 2


async def test_diverged_physics_spoils_the_try_only(client_factory):
    async with client_factory(task="unstable") as client:
        message = await _step_into_fault(client)
        assert "physics diverged" in message and "reset" in message
        assert "cannot continue" in await call_error(client, "step", target=[0, 0, 0.1], gripper=0)
        assert (await call_ok(client, "reset"))["try"] == 2


async def test_recording_survives_a_crash(client_factory):
    from tests.server.video_probe import probe

    async with client_factory(task="crash") as client:
        await call_ok(client, "reset")
        started = await call_ok(client, "record", action="start", width=32, height=32)
        await call_ok(client, "step", target=[0, 0, 0.1], gripper=0, max_steps=2)
        await call_error(client, "step", target=[0, 0, 0.1], gripper=0)
        assert "no recording is running" in await call_error(client, "record", action="stop")
    assert probe(Path(started["path"]))["codec"] == "h264"


async def test_an_internal_error_in_the_worker_is_a_clear_tool_error_and_the_session_goes_on(client_factory, tmp_path):
    # The "bug" task raises ZeroDivisionError on its third control step: not a simulator failure
    # but a bug, answered by the worker as an internal error. The process lives; the try is spoiled.
    async with client_factory(task="bug") as client:
        message = await _step_into_fault(client)
        assert message == (
            "Error executing tool step: the simulator raised ZeroDivisionError: float division by zero (a bug "
            "injected into the fake 'bug' task); call reset to start a new try."
        )
        assert "cannot continue" in await call_error(client, "step", target=[0, 0, 0.1], gripper=0)
        opening = await call_ok(client, "reset")
        assert opening["try"] == 2
        assert (await call_ok(client, "step", target=[0, 0, 0.1], gripper=0, max_steps=2))["steps"] == 2
        assert (await call_ok(client, "check_success"))["try"] == 2
    folder = session_dir(tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["simulator_crashes"] == 0 and meta["num_tries"] == 2, "the same simulator served both tries"
    calls = [json.loads(line) for line in (folder / "tool_calls.jsonl").read_text().splitlines()]
    assert [c["error"] is not None for c in calls] == [False, False, True, True, False, False, False]
    # The traceback is for a developer: in the session's worker log, never in what the model reads.
    log = (folder / "worker.log").read_text()
    assert "Traceback (most recent call last)" in log and "ZeroDivisionError" in log and "_inject_fault" in log
    assert "Traceback" not in message


async def test_a_huge_simulator_error_reaches_the_model_and_the_log_capped(client_factory, tmp_path: Path):
    async with client_factory(task="loud") as client:  # the third step fails with an 8 MB message
        message = await _step_into_fault(client)
        assert "the fake 'loud' task failed: xxx" in message and "more characters" in message
        assert len(message) < 3000, "the model reads the start of the message and how much was cut"
        assert (await call_ok(client, "reset"))["try"] == 2
    folder = session_dir(tmp_path)
    assert (folder / "worker.log").stat().st_size < 100_000, "the log keeps the start of the message, not 8 MB"
    calls = (folder / "tool_calls.jsonl").read_text()
    assert len(calls) < 100_000
