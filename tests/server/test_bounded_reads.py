"""Files from outside are read bounded (`faea.server.files.read_bounded`): replay, export, audit and report
exit 2 at once, with the reason, for a link to /dev/zero, a FIFO, a file over its size or JSON nested too
deep, and never hang, run out of memory or print a traceback."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

from faea.server.files import MAX_JSON_DEPTH, RefusedFileError, read_bounded, read_json
from tests.conftest import call_ok, connect, faea_command

pytestmark = pytest.mark.anyio


def _zero(path: Path) -> None:
    path.symlink_to("/dev/zero")


def _fifo(path: Path) -> None:
    os.mkfifo(path)


def _deep(path: Path) -> None:
    path.write_text("[" * 200_000 + "]" * 200_000)


HOSTILE: dict[str, tuple[Callable[[Path], None], str]] = {
    "dev-zero": (_zero, "not a regular file (a character device)"),
    "fifo": (_fifo, "not a regular file (a FIFO)"),
    "deep": (_deep, f"nested deeper than {MAX_JSON_DEPTH} levels"),
}


@pytest.fixture(scope="module")
def solved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A session folder of a solved fake pick-and-place (episode.json, meta.json, tool_calls.jsonl)."""
    import anyio

    root = tmp_path_factory.mktemp("solved")

    async def solve() -> None:
        async with connect(root) as client:
            state = (await call_ok(client, "reset"))["state"]
            await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=100, tolerance=0.001)
            await call_ok(client, "step", target=state["cube_pos"], gripper=1, max_steps=2)
            await call_ok(client, "step", target=state["goal_pos"], gripper=1, max_steps=100)

    anyio.run(solve)
    (folder,) = root.iterdir()
    return folder


def _with(solved: Path, tmp_path: Path, name: str, kind: str) -> Path:
    """A copy of the solved folder whose file `name` is made hostile in the way `kind` says."""
    folder = shutil.copytree(solved, tmp_path / "run")
    (folder / name).unlink()
    HOSTILE[kind][0](folder / name)
    return folder


def _faea(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(faea_command(*args), capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("kind", sorted(HOSTILE))
@pytest.mark.parametrize("name", ["episode.json", "meta.json"])
def test_replay_refuses_a_hostile_file_at_once(solved: Path, tmp_path: Path, name: str, kind: str):
    done = _faea("replay", str(_with(solved, tmp_path, name, kind)))
    assert done.returncode == 2, done.stderr
    assert HOSTILE[kind][1] in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_audit_refuses_a_hostile_tool_log_at_once(solved: Path, tmp_path: Path, kind: str):
    folder = _with(solved, tmp_path, "tool_calls.jsonl", kind)
    done = _faea("audit", str(folder))
    if kind == "deep":  # one line of the log is not a record: said, and the rest is audited
        assert done.returncode == 1 and "could not read all of the tool-call log" in done.stdout, done.stdout
        return
    assert done.returncode == 2 and HOSTILE[kind][1] in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_report_and_export_refuse_a_hostile_meta_at_once(solved: Path, tmp_path: Path, kind: str):
    batch = tmp_path / "batch" / "fake" / "pick-place"
    batch.mkdir(parents=True)
    folder = shutil.copytree(solved, batch / "seed-0")
    (folder / "meta.json").unlink()
    HOSTILE[kind][0](folder / "meta.json")
    for command in (
        ["report", str(tmp_path / "batch")],
        ["export", str(folder), "--format", "hdf5", "--out", str(tmp_path / "x")],
    ):
        done = _faea(*command)
        assert done.returncode == 2, (command, done.stderr)
        assert HOSTILE[kind][1] in done.stderr and "Traceback" not in done.stderr


def test_a_file_over_its_bound_is_refused_however_it_reports_its_size(tmp_path: Path):
    big = tmp_path / "big.json"
    big.write_text(json.dumps({"x": "y" * 2000}))
    with pytest.raises(RefusedFileError, match="more than 1000 bytes"):
        read_bounded(big, 1000)
    assert read_json(big, 10_000)["x"] == "y" * 2000


def test_an_edited_episode_is_not_a_valid_one(solved: Path, tmp_path: Path):
    episode = json.loads((solved / "episode.json").read_text())
    for change, reason in (
        ({"steps": episode["steps"] + 7}, "an episode ends at its success step"),
        ({"settle_steps": 10**6}, "'settle_steps' must be an integer in 0..60"),
        ({"seed": 10**400}, "'seed' must be an integer in 0..2147483647"),
    ):
        path = tmp_path / "edited.json"
        path.write_text(json.dumps({**episode, **change}))
        done = _faea("replay", str(path))
        assert done.returncode == 2 and reason in done.stderr, done.stderr
