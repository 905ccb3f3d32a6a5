"""The ManiSkill3 adapter against the real simulator (SAPIEN on Mesa's lavapipe when there is no GPU).

Where a Vulkan device is missing the simulator tests are skipped with the adapter's own message
(failed under CI, where `make install` provides it),
and the error path itself is tested for real in a subprocess whose Vulkan loader finds no driver.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from faea.adapters.base import Action
from faea.adapters.conformance import check_adapter
from faea.adapters.registry import get_benchmark
from tests.conftest import call_error, import_or_skip, require_maniskill

import_or_skip("mani_skill", "ManiSkill is an extra: pip install faea[maniskill]")

PAPER_TASKS = [
    "PickCube-v1",
    "PushCube-v1",
    "PullCube-v1",
    "LiftPegUpright-v1",
    "StackCube-v1",
    "PokeCube-v1",
    "RollBall-v1",
    "PlaceSphere-v1",
    "PickSingleYCB-v1",
    "TurnFaucet-v1",
    "StackPyramid-v1",
    "PegInsertionSide-v1",
    "PlugCharger-v1",
    "AssemblingKits-v1",
]
ASSET_PACKS = {
    "PickSingleYCB-v1": "ycb",
    "TurnFaucet-v1": "partnet_mobility_faucet",
    "AssemblingKits-v1": "assembling_kits",
}
OFFLINE_TASKS = [t for t in PAPER_TASKS if t not in ASSET_PACKS]
ROOT = Path(__file__).parents[2]

# What each task's privileged state must name, besides hand_pos and gripper_opening.
EXPECTED_FIELDS = {
    "PickCube-v1": {"cube_pos", "cube_rpy", "goal_pos", "is_grasped"},
    "PushCube-v1": {"cube_pos", "goal_pos"},
    "PullCube-v1": {"cube_pos", "goal_pos"},
    "LiftPegUpright-v1": {"peg_pos", "peg_rpy"},
    "StackCube-v1": {"cubeA_pos", "cubeB_pos"},
    "PokeCube-v1": {"cube_pos", "peg_pos", "goal_pos"},
    "RollBall-v1": {"ball_pos", "goal_pos"},
    "PlaceSphere-v1": {"sphere_pos", "bin_pos"},
    "StackPyramid-v1": {"cubeA_pos", "cubeB_pos", "cubeC_pos"},
    "PegInsertionSide-v1": {"peg_pos", "peg_half_size", "box_hole_pos", "box_hole_radius"},
    "PlugCharger-v1": {"charger_pos", "receptacle_pos", "goal_pos"},
}


@pytest.fixture(scope="module")
def benchmark():
    require_maniskill()
    return get_benchmark("maniskill")


@pytest.fixture(scope="module")
def pick_cube(benchmark):
    adapter = benchmark.make("PickCube-v1")
    yield adapter
    adapter.close()


def test_catalogue_lists_the_paper_tasks_without_importing_the_simulator():
    code = (
        "import sys; from faea.adapters.registry import get_benchmark; "
        "ids = [t.id for t in get_benchmark('maniskill').tasks() if t.suite == 'paper']; "
        "print(','.join(ids)); print(any(m in sys.modules for m in ('mani_skill', 'sapien', 'torch')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    ids, imported = done.stdout.split()
    assert ids.split(",") == PAPER_TASKS
    assert imported == "False"


@pytest.mark.parametrize("task", OFFLINE_TASKS)
def test_offline_task_conforms_and_names_its_objects(benchmark, task):
    adapter = benchmark.make(task)
    try:
        assert check_adapter(adapter) == []
        adapter.reset(0)
        state = adapter.state()
        assert {"hand_pos", "gripper_opening"} | EXPECTED_FIELDS[task] <= set(state)
        # Seeds select ManiSkill's randomized episode: another seed, another scene.
        adapter.reset(1)
        assert adapter.state() != state
        assert adapter.success() is False
        assert adapter.action_spec.max_episode_steps > 0 and adapter.action_spec.control_hz == 20.0
    finally:
        adapter.close()


def test_targets_are_world_frame_and_reached(pick_cube):
    pick_cube.reset(0)
    target = pick_cube.hand_position() + np.array([0.06, -0.05, -0.08])
    for _ in range(25):
        pick_cube.apply(Action(tuple(target), -1.0))
    assert np.linalg.norm(pick_cube.hand_position() - target) < 0.004


def test_targets_are_world_frame_for_a_rotated_robot_base(benchmark):
    # RollBall's robot stands at (-0.1, 1.0) facing -y: the base-frame conversion must rotate.
    adapter = benchmark.make("RollBall-v1")
    try:
        assert adapter.action_spec.base_facing == (0.0, -1.0, 0.0) and adapter.action_spec.base_position[1] == 1.0
        target = adapter.hand_position() + np.array([0.05, -0.06, -0.05])
        for _ in range(25):
            adapter.apply(Action(tuple(target), -1.0))
        assert np.linalg.norm(adapter.hand_position() - target) < 0.004
    finally:
        adapter.close()


def test_gripper_follows_the_shared_convention(pick_cube):
    pick_cube.reset(0)
    hand = tuple(pick_cube.hand_position())
    for _ in range(6):
        pick_cube.apply(Action(hand, 1.0))
    assert pick_cube.state()["gripper_opening"] < 0.005  # +1: fully closed
    for _ in range(6):
        pick_cube.apply(Action(hand, -1.0))
    assert pick_cube.state()["gripper_opening"] > 0.075  # -1: fully open (8 cm)


def test_success_is_maniskills_own_signal(pick_cube):
    # Carry the cube to the goal by hand (no strategy): evaluate()["success"] comes on at rest.
    pick_cube.reset(2)
    state = pick_cube.state()
    cube, goal = np.array(state["cube_pos"]), np.array(state["goal_pos"])
    for target, gripper, steps in [(cube + np.array([0, 0, 0.06]), -1, 8), (cube, -1, 6), (cube, 1, 4), (goal, 1, 20)]:
        for _ in range(steps):
            pick_cube.apply(Action(tuple(target), float(gripper)))
    assert pick_cube.state()["is_grasped"] is True
    assert pick_cube.success() is True
    assert bool(pick_cube._sim.evaluate()["success"][0]) is True


def test_render_is_a_real_picture(pick_cube):
    image = pick_cube.render("render_camera", 96, 64)
    assert image.shape == (64, 96, 3) and image.dtype == np.uint8
    assert image.std() > 10  # a scene, not a blank frame


def _make_in_subprocess(tasks: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    """Build each task in a fresh interpreter (ManiSkill reads MS_ASSET_DIR at import); print its error."""
    code = textwrap.dedent(
        f"""
        from faea.adapters.registry import get_benchmark
        from faea.adapters.maniskill import ManiSkillUnavailableError
        for task in {tasks!r}:
            try:
                get_benchmark("maniskill").make(task).close()
                print("MADE:", task)
            except ManiSkillUnavailableError as exc:
                print("ERROR:", exc)
        """
    )
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,  # ManiSkill's download prompt would read here: it must never ask
        env={**os.environ, **env},
    )


def test_missing_vulkan_device_is_one_clear_error():
    nowhere = "/nonexistent/vulkan_icd.json"
    done = _make_in_subprocess(["PickCube-v1"], {"VK_ICD_FILENAMES": nowhere, "VK_DRIVER_FILES": nowhere})
    assert done.returncode == 0, done.stderr
    message = done.stdout
    assert message.startswith("ERROR: ManiSkill (SAPIEN) needs a Vulkan device"), message
    assert "tools/install-vulkan.sh" in message
    assert "Traceback" not in done.stderr
    # The versions the message asks for are the ones the script installs and accepts.
    script = (ROOT / "tools" / "install-vulkan.sh").read_text()
    mesa, drm = (re.search(rf'^{name}="([^"]+)"$', script, re.M).group(1) for name in ("MESA_BPO", "DRM_BPO"))
    accepted = set(re.findall(r'"\$\(mesa_major\)" -(?:ge|lt) (\d+)', script))
    assert len(accepted) == 1, f"install-vulkan.sh checks more than one minimum Mesa: {accepted}"
    (minimum,) = accepted
    assert mesa.split(".")[0] == minimum, f"the script pins Mesa {mesa} but accepts Mesa >= {minimum}"
    assert f"mesa-vulkan-drivers={mesa}" in message and f"libdrm2 and libdrm-amdgpu1 at {drm}" in message, message
    assert set(re.findall(r"Mesa >= (\d+)", message)) == {minimum}, message


@pytest.mark.anyio
async def test_missing_asset_pack_is_reported_through_the_tools(client_factory, tmp_path: Path, monkeypatch):
    # An empty MS_ASSET_DIR: the worker must fail at start-up naming the pack, never prompt or hang.
    monkeypatch.setenv("MS_ASSET_DIR", str(tmp_path / "assets"))
    async with client_factory(benchmark="maniskill", task="PickSingleYCB-v1") as client:
        message = await call_error(client, "reset")
    assert "the simulator failed to start" in message
    assert "PickSingleYCB-v1 needs the ManiSkill asset pack(s) ycb" in message, message
    assert "`python -m mani_skill.utils.download_asset ycb`" in message
    assert str(tmp_path / "assets") in message


def test_every_asset_pack_task_names_its_pack_and_download_command(tmp_path: Path):
    done = _make_in_subprocess(list(ASSET_PACKS), {"MS_ASSET_DIR": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) == len(ASSET_PACKS), done.stdout
    for line, (task, pack) in zip(lines, ASSET_PACKS.items(), strict=True):
        assert line.startswith(f"ERROR: {task} needs the ManiSkill asset pack(s) {pack}, "), line
        assert f"`python -m mani_skill.utils.download_asset {pack}`" in line


def test_the_catalogue_marks_the_tasks_that_need_an_asset_pack():
    from mani_skill.utils.registration import REGISTERED_ENVS

    from faea.adapters import maniskill, maniskill_setup

    needs = {t.id: t.needs for t in maniskill.ManiSkillBenchmark().tasks()}
    assert {task for task, need in needs.items() if need} == set(ASSET_PACKS)
    for task, pack in ASSET_PACKS.items():
        assert pack in needs[task]
        # The static table (no ManiSkill import to list tasks) agrees with ManiSkill's own registry.
        assert tuple(REGISTERED_ENVS[task].asset_download_ids) == maniskill_setup.ASSET_PACKS[task]
    assert not any(needs[task] for task in OFFLINE_TASKS)
