"""ManiSkill trajectories in ManiSkill's own format: its replay tool reproduces them and converts their observations."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import anyio
import h5py
import pytest

from faea.adapters.registry import BenchmarkUnavailableError
from faea.export import ExportOptions, export_runs
from tests.conftest import import_or_skip, skip_unless_installed
from tests.export.conftest import solve

import_or_skip("mani_skill", "ManiSkill is an extra: pip install faea[maniskill]")


@pytest.fixture(scope="module", autouse=True)
def vulkan_device() -> None:
    from faea.adapters.maniskill import vulkan_device_summary

    try:
        vulkan_device_summary()
    except BenchmarkUnavailableError as exc:
        skip_unless_installed(str(exc))


def test_maniskill_trajectory_replays_with_maniskills_tool(runs: Path, tmp_path: Path):
    folder = solve(runs, "maniskill", "PickCube-v1")
    record = anyio.run(lambda: export_runs([folder], ExportOptions("maniskill", tmp_path / "data")))
    assert record["refused"] == [] and record["episodes_exported"] == 1
    (trajectories,) = (Path(p) for p in record["datasets"])
    h5_path = trajectories / "trajectory.none.pd_ee_pose.physx_cpu.h5"
    info = json.loads(h5_path.with_suffix(".json").read_text())
    (episode,) = info["episodes"]
    assert info["env_info"]["env_id"] == "PickCube-v1" and episode["control_mode"] == "pd_ee_pose"
    assert episode["reset_kwargs"] == {"seed": 0} and episode["info"]["success"]
    assert episode["elapsed_steps"] == episode["faea"]["settle_steps"] + episode["faea"]["episode_steps"]
    with h5py.File(h5_path, "r") as f:
        traj = f["traj_0"]
        steps = episode["elapsed_steps"]
        assert traj["actions"].shape == (steps, 7) and traj["success"][-1]
        assert traj["env_states/actors/cube"].shape == (steps + 1, 13)
        assert traj["env_states/articulations/panda"].shape[0] == steps + 1
    # ManiSkill's own tool: replay the actions from the reset, and record them with state observations.
    replay(h5_path, "-o", "state", "--save-traj")
    with h5py.File(trajectories / "trajectory.state.pd_ee_pose.physx_cpu.h5", "r") as f:
        assert f["traj_0/obs"].shape[0] == steps + 1 and f["traj_0/success"][-1]
    # The same steps as joint targets: ManiSkill converts these to its other control modes.
    joints = trajectories / "trajectory.none.pd_joint_pos.physx_cpu.h5"
    with h5py.File(joints, "r") as f:
        assert f["traj_0/actions"].shape == (steps, 8)
    replay(joints)
    replay(joints, "-c", "pd_joint_delta_pos", "--save-traj")
    with h5py.File(trajectories / "trajectory.none.pd_joint_delta_pos.physx_cpu.h5", "r") as f:
        assert f["traj_0/success"][-1]


def replay(path: Path, *options: str) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "mani_skill.trajectory.replay_trajectory", "--traj-path", str(path), *options],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "1/1=100.00% demos saved" in done.stdout + done.stderr, (done.stdout + done.stderr)[-3000:]
