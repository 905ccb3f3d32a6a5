"""``faea/Sim-v0``: a Gymnasium env over the agent's abstraction, checked by gymnasium's own env checker,
seeded like the MCP tools, its rollouts recorded and replayed like an agent's."""

from __future__ import annotations

import base64
import json
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import faea.gym  # noqa: F401  (registers faea/Sim-v0)
from faea.server.images import decode_png
from tests.conftest import call_ok, connect, faea_command

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # the checker's notes on unbounded boxes


@pytest.mark.parametrize(("benchmark", "task", "size"), [("fake", "pick-place", 7), ("metaworld", "reach-v3", 4)])
def test_the_env_passes_gymnasiums_checker(tmp_path: Path, benchmark: str, task: str, size: int):
    env = gymnasium.make("faea/Sim-v0", benchmark=benchmark, task=task, out=str(tmp_path))
    try:
        check_env(env.unwrapped, skip_render_check=True)
        assert env.action_space.shape == (size,), "target, orientation where controllable, gripper"
        obs, info = env.reset(seed=1)
        assert env.observation_space.contains(obs) and info["instruction"]
    finally:
        env.close()


@pytest.mark.anyio
async def test_seeds_are_the_tools_seeds(tmp_path: Path):
    env = gymnasium.make("faea/Sim-v0", benchmark="metaworld", task="pick-place-v3", out=str(tmp_path / "gym"))
    try:
        obs, _ = env.reset(seed=7)
    finally:
        env.close()
    async with connect(tmp_path / "mcp", benchmark="metaworld", task="pick-place-v3") as client:
        state = (await call_ok(client, "reset", seed=7))["state"]
    assert np.allclose(obs["object_pos"], state["object_pos"]) and np.allclose(obs["goal_pos"], state["goal_pos"])


def test_a_rollout_is_recorded_and_replays(tmp_path: Path):
    env = gymnasium.make("faea/Sim-v0", benchmark="fake", task="pick-place", out=str(tmp_path), cameras=["top"])
    try:
        obs, _ = env.reset(seed=4)
        assert obs["images"]["top"].shape == (128, 128, 3) and obs["images"]["top"].dtype == np.uint8
        cube, goal, down = obs["cube_pos"], obs["goal_pos"], [180.0, 0.0, 0.0]
        terminated = False
        for target, gripper, steps in ((cube, -1.0, 30), (cube, 1.0, 2), (goal, 1.0, 40)):
            for _ in range(steps):
                obs, reward, terminated, truncated, info = env.step(np.array([*target, *down, gripper]))
                if terminated:
                    break
        assert terminated and reward == 1.0 and info["success"] and not truncated
        folder = env.unwrapped.session_dir
    finally:
        env.close()
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["agent"] == "gym" and meta["success"] and meta["tool_calls"] > 40
    done = subprocess.run(faea_command("replay", str(folder)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["success_step"] == info["t"]


@pytest.mark.anyio
async def test_frames_come_as_arrays_with_the_pixels_get_obs_shows(tmp_path: Path):
    env = gymnasium.make("faea/Sim-v0", benchmark="fake", task="pick-place", out=str(tmp_path / "gym"), cameras=["top"])
    try:
        obs, _ = env.reset(seed=4)
    finally:
        env.close()
    async with connect(tmp_path / "mcp", benchmark="fake", task="pick-place") as client:
        await call_ok(client, "reset", seed=4)
        shown = await client.call_tool("get_obs", {"camera": "top", "width": 128, "height": 128})
    png = next(block for block in shown.content if block.type == "image")
    assert np.array_equal(obs["images"]["top"], decode_png(base64.b64decode(png.data))), "the same pixels, no loss"


def test_the_old_module_path_still_registers_the_same_env():
    done = subprocess.run(
        [sys.executable, "-c", "import gymnasium, faea.server.gym_env as old, faea.gym as new; "
         "assert old.FaeaSimEnv is new.FaeaSimEnv and gymnasium.spec('faea/Sim-v0').entry_point is new.FaeaSimEnv"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
