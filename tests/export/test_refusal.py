"""Only successful, replay-verified, untampered episodes become training data; the rest are refused, with reasons."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from faea.server.session.episode import actions_digest
from tests.conftest import faea_command
from tests.export.conftest import solve


def _edit(path: Path, **changes) -> None:
    record = json.loads(path.read_text())
    record.update(changes)
    path.write_text(json.dumps(record))


def test_export_refuses_unsuccessful_and_tampered_runs(runs: Path, tmp_path: Path):
    good = solve(runs, "fake", "pick-place")
    batch = tmp_path / "batch"
    shutil.copytree(good, batch / "fake" / "pick-place" / "seed-0")
    tampered = shutil.copytree(good, batch / "fake" / "pick-place" / "seed-1")
    episode = json.loads((tampered / "episode.json").read_text())
    episode["actions"][-1]["target"][0] += 0.05  # moved the last target: not the episode the success was for
    (tampered / "episode.json").write_text(json.dumps(episode))
    reseeded = shutil.copytree(good, batch / "fake" / "pick-place" / "seed-2")
    # Consistent files, but another scene: the same actions no longer solve it, and the re-run says so.
    _edit(reseeded / "episode.json", seed=7)
    _edit(reseeded / "meta.json", seed=7)
    unfinished = shutil.copytree(good, batch / "fake" / "reach" / "seed-0")
    _edit(unfinished / "meta.json", finished=False, stop_reason="interrupted")
    failed = shutil.copytree(good, batch / "fake" / "reach" / "seed-1")
    _edit(failed / "meta.json", success=False, server_success=False, stop_reason="turn_limit")
    (failed / "episode.json").unlink()
    assert actions_digest(episode["actions"]) != json.loads((tampered / "meta.json").read_text())["episode_digest"]

    done = subprocess.run(
        faea_command(
            "export",
            str(batch),
            "--format",
            "hdf5",
            "--out",
            str(tmp_path / "out"),
            "--image-size",
            "32",
            "--parallel",
            "2",
        ),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["runs"] == 5 and summary["episodes_exported"] == 1 and summary["refused"] == 4
    record = json.loads((tmp_path / "out" / "export.json").read_text())
    reasons = {Path(r["run"]).relative_to(batch).as_posix(): r["reason"] for r in record["refused"]}
    assert "digest mismatch" in reasons["fake/pick-place/seed-1"]
    assert "did not succeed" in reasons["fake/pick-place/seed-2"]
    assert "did not finish (stop_reason: interrupted)" in reasons["fake/reach/seed-0"]
    assert "not solved (stop_reason: turn_limit)" in reasons["fake/reach/seed-1"]
    assert [Path(e["run"]).relative_to(batch).as_posix() for e in record["exported"]] == ["fake/pick-place/seed-0"]
    assert done.stderr.count("faea: refused ") == 4 and "1 of 5 runs exported" in done.stderr

    replayed = subprocess.run(
        faea_command("replay", str(tmp_path / "out" / "fake" / "pick-place.hdf5")), capture_output=True, text=True
    )
    assert replayed.returncode == 0, replayed.stderr
    report = json.loads(replayed.stdout)
    assert report["demo"] == "demo_0" and report["success"] and report["max_state_error"] == 0.0

    nothing = subprocess.run(
        faea_command("export", str(batch / "fake" / "reach"), "--format", "hdf5", "--out", str(tmp_path / "o2")),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert nothing.returncode == 1 and "0 of 2 runs exported" in nothing.stderr
    again = subprocess.run(
        faea_command(
            "export", str(batch / "fake" / "pick-place" / "seed-0"), "--format", "hdf5", "--out", str(tmp_path / "out")
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert again.returncode == 2 and "already exists" in again.stderr, "an earlier export is never appended to"


def test_export_options_are_checked(runs: Path, tmp_path: Path):
    good = solve(runs, "fake", "reach")
    bad_size = subprocess.run(
        faea_command("export", str(good), "--format", "hdf5", "--out", str(tmp_path), "--image-size", "9x"),
        capture_output=True,
        text=True,
    )
    assert bad_size.returncode == 2 and "is not an image size" in bad_size.stderr
    wrong = subprocess.run(
        faea_command("export", str(good), "--format", "maniskill", "--out", str(tmp_path / "m")),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert wrong.returncode == 1 and "holds ManiSkill episodes only" in wrong.stderr
    camera = subprocess.run(
        faea_command("export", str(good), "--format", "hdf5", "--out", str(tmp_path / "c"), "--cameras", "nope"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (
        camera.returncode == 1 and "unknown camera(s) nope" in camera.stderr and "valid cameras: top" in camera.stderr
    )


def _pick_place_lines(state: dict) -> str:
    cube, goal = state["cube_pos"], state["goal_pos"]
    return (
        f"step {cube[0]} {cube[1]} {cube[2]} -1 100 0.001\nstep {cube[0]} {cube[1]} {cube[2]} 1 2\n"
        f"step {goal[0]} {goal[1]} {goal[2]} 1 100 0.001\nsuccess\nquit\n"
    )


def test_solve_and_debug_sessions_with_a_verified_success_export(tmp_path: Path):
    solved = subprocess.run(
        faea_command("solve", "--benchmark", "fake", "--task", "pick-place", "--out", str(tmp_path / "solve")),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert solved.returncode == 0, solved.stderr
    solve_session = tmp_path / "solve" / "fake" / "pick-place" / "seed-0"  # where `faea run` puts a run
    # A person in the REPL: the fake's scene at seed 0 is the same in every process.
    from faea.adapters.registry import get_benchmark

    adapter = get_benchmark("fake").make("pick-place")
    adapter.reset(0)
    debug = subprocess.run(
        faea_command("debug", "--benchmark", "fake", "--task", "pick-place", "--out", str(tmp_path / "debug")),
        input="reset\n" + _pick_place_lines(adapter.state()),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert debug.returncode == 0 and '"success": true' in debug.stdout, debug.stdout + debug.stderr
    (debug_session,) = (tmp_path / "debug").iterdir()
    unsolved = subprocess.run(
        faea_command("debug", "--benchmark", "fake", "--task", "reach", "--out", str(tmp_path / "unsolved")),
        input="reset\nstep 0 0 0.1 -1 5\nquit\n",
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert unsolved.returncode == 0
    (unsolved_session,) = (tmp_path / "unsolved").iterdir()
    out = tmp_path / "data"
    done = subprocess.run(
        faea_command(
            "export",
            str(solve_session),
            str(debug_session),
            str(unsolved_session),
            "--format",
            "hdf5",
            "--out",
            str(out),
        ),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "export.json").read_text())
    assert sorted(Path(e["run"]).name for e in record["exported"]) == sorted([solve_session.name, debug_session.name])
    (refused,) = record["refused"]
    assert refused["run"] == str(unsolved_session) and "no try of this session succeeded (1 try" in refused["reason"]


@pytest.mark.anyio
async def test_failed_tries_are_exported_only_when_asked_and_flagged(tmp_path: Path):
    """A session with a failed try, then a successful one: `--include-failures` adds the failed try,
    re-run to the state it ended in, flagged ``outcome: failed`` in the dataset and in export.json; an
    edited failed try is refused with the reason. Without the option, the success alone."""
    import h5py

    from tests.conftest import call_ok, connect, session_dir

    async with connect(tmp_path / "runs") as client:
        await call_ok(client, "reset", seed=4)
        await call_ok(client, "step", target=[0.0, 0.0, 0.3], gripper=-1, max_steps=20)
        state = (await call_ok(client, "reset", seed=4))["state"]
        await call_ok(client, "step", target=state["cube_pos"], gripper=-1, max_steps=100, tolerance=0.001)
        await call_ok(client, "step", target=state["cube_pos"], gripper=1, max_steps=2)
        assert (await call_ok(client, "step", target=state["goal_pos"], gripper=1, max_steps=100))["success"]
        await call_ok(client, "reset", seed=5)  # try 3: failed without a step
    session = session_dir(tmp_path / "runs")

    from faea.export import ExportOptions, export_runs

    async def export(out: str, failures: bool = True) -> dict:
        options = ExportOptions("hdf5", tmp_path / out, size=(32, 32), parallel=1, include_failures=failures)
        return await export_runs([session], options)

    plain = await export("plain", failures=False)
    assert [(e["try"], e["outcome"]) for e in plain["exported"]] == [(2, "success")]
    record = await export("with-failures")
    assert [(e["try"], e["outcome"], e["steps"]) for e in record["exported"]] == [(2, "success", 19), (1, "failed", 20)]
    assert record["failed_tries_exported"] == 1
    (empty,) = [r for r in record["refused"] if "(try 3)" in r["run"]]
    assert "ran no control step" in empty["reason"]
    with h5py.File(record["exported"][0]["dataset"]) as f:
        outcomes = {name: f["data"][name].attrs["outcome"] for name in f["data"]}
    assert outcomes["demo_0"] == "success" and outcomes["demo_1"] == "failed"
    _edit(session / "episodes" / "try-1.json", seed=5)  # another scene: not the try that ran
    record = await export("edited")
    assert [e["try"] for e in record["exported"] if e["outcome"] == "failed"] != [1]
    (refused,) = [r for r in record["refused"] if "(try 1)" in r["run"]]
    assert "did not end in its recorded state" in refused["reason"], refused
