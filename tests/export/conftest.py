"""Runs to export: real scripted-agent runs (`faea run`'s code path), made once per test session (the
exports only read them; a test that edits one edits a copy)."""

from __future__ import annotations

import os
from pathlib import Path

import anyio
import pytest

from faea.launcher.run import RunRequest, run_task, task_folder


def solve(root: Path, benchmark: str, task: str, seed: int = 0) -> Path:
    """A successful, replay-verified run folder of the scripted agent (as `faea run` leaves it)."""
    request = RunRequest(benchmark, task, seed, agent="scripted")
    folder = task_folder(root, request)
    if (folder / "meta.json").exists():  # solved earlier in this session: the same run
        return folder
    meta = anyio.run(lambda: run_task(request, folder, on_notice=lambda _: None))
    assert meta["success"] and meta["replay_success"], meta
    return folder


@pytest.fixture(scope="session")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The root that `solve` puts the session's runs under."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    return tmp_path_factory.mktemp("runs")
