"""Vision-only mode through a real MCP client on MetaWorld: no poses, and cameras an agent can measure with.

The state keeps proprioception and the goal; get_obs returns RGB, a 16-bit depth image and the
camera's intrinsics and extrinsics, and a known object's pixel back-projects to within 1 cm of
where the (privileged) state says it is, on a corner camera that MetaWorld turns 180° too.
"""

from __future__ import annotations

import base64
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from faea.contract.rotations import rpy_to_matrix
from faea.server.images import decode_depth_png
from tests.conftest import call_error, call_ok, connect, faea_command

pytestmark = pytest.mark.anyio
TASK = "pick-place-v3"


def top_of(state: dict, scene: dict, name: str) -> np.ndarray:
    """The centre of an object's top face (world, metres) from the privileged state and its box."""
    box = scene["geometry"]["objects"][name]
    rotation = rpy_to_matrix(state.get(f"{name}_rpy", [0, 0, 0]))
    return np.asarray(state[f"{name}_pos"]) + rotation @ np.add(box["center"], [0, 0, box["size"][2]])


def project(camera: dict, point: np.ndarray) -> tuple[int, int]:
    p = np.asarray(camera["extrinsics"]) @ [*point, 1.0]
    u, v, w = np.asarray(camera["intrinsics"]) @ p[:3]
    return round(u / w), round(v / w)


def back_project(camera: dict, u: int, v: int, depth: float) -> np.ndarray:
    ray = np.linalg.solve(np.asarray(camera["intrinsics"]), [u, v, 1.0]) * depth
    extrinsics = np.asarray(camera["extrinsics"])
    return extrinsics[:3, :3].T @ (ray - extrinsics[:3, 3])


async def test_vision_mode_hides_poses_and_keeps_the_hand_and_goal(tmp_path: Path):
    async with connect(tmp_path, benchmark="metaworld", task=TASK, observation="vision") as client:
        opening = await call_ok(client, "reset", seed=3)
        observed = await call_ok(client, "get_obs")
        stepped = await call_ok(client, "step", target=opening["state"]["hand_pos"], gripper=-1, max_steps=3)
        descriptions = {t.name: t.description for t in (await client.list_tools()).tools}
    for state in (opening["state"], stepped["state"]):
        assert set(state) == {"hand_pos", "hand_rpy", "gripper_opening", "goal_pos"}, state
    assert set(observed) == {"t", "hand_pos", "hand_rpy", "gripper_opening", "goal_pos"}
    assert opening["geometry"] == {"objects": ["object"], "regions": {"goal": {}}}, "names stay, sizes go"
    assert opening["goal"]["predicates"] == [{"name": "At", "object": "object", "target": "goal"}]
    assert "vision-only" in opening["observation"] and "Vision-only" in descriptions["get_obs"]


@pytest.mark.parametrize("camera", ["corner", "behindGripper"])
async def test_depth_and_camera_matrices_back_project_a_known_object_within_1_cm(tmp_path: Path, camera: str):
    async with connect(tmp_path / "state", benchmark="metaworld", task=TASK) as client:
        privileged = await call_ok(client, "reset", seed=3)
    top = top_of(privileged["state"], privileged, "object")
    async with connect(tmp_path / "vision", benchmark="metaworld", task=TASK, observation="vision") as client:
        await call_ok(client, "reset", seed=3)
        result = await client.call_tool("get_obs", {"camera": camera, "width": 320, "height": 240})
        text, rgb, depth_png = result.content
        observation = json.loads(text.text)
        u, v = project(observation["camera"], top)
        asked = await call_ok(client, "get_obs", camera=camera, width=320, height=240, depth=False, pixels=[[u, v]])
    camera_json = observation["camera"]
    assert camera_json["name"] == camera and (camera_json["width"], camera_json["height"]) == (320, 240)
    assert rgb.mime_type == depth_png.mime_type == "image/png"
    depth = decode_depth_png(base64.b64decode(depth_png.data))
    assert depth.shape == (240, 320) and 0 <= u < 320 and 0 <= v < 240
    seen = back_project(camera_json, u, v, float(depth[v, u]))
    assert np.linalg.norm(seen - top) < 0.01, (seen, top)
    point = asked["pixels"][0]
    assert point["pixel"] == [u, v] and np.linalg.norm(np.asarray(point["world"]) - top) < 0.01
    assert "object_pos" not in asked and "camera" in asked, "matrices without the depth image"


async def test_success_in_vision_mode_is_the_benchmarks_own(tmp_path: Path):
    async with connect(tmp_path, benchmark="metaworld", task="reach-v3", observation="vision") as client:
        goal = (await call_ok(client, "reset"))["state"]["goal_pos"]
        reached = await call_ok(client, "step", target=goal, gripper=-1, max_steps=200, tolerance=0.005)
        verdict = await call_ok(client, "check_success")
    assert reached["success"] and verdict["success"]


async def test_a_simulator_without_depth_cameras_refuses_vision_mode(tmp_path: Path):
    async with connect(tmp_path / "vision", observation="vision") as client:
        message = await call_error(client, "reset")
    assert "fake has no depth cameras" in message and "metaworld" in message
    async with connect(tmp_path / "state") as client:
        await call_ok(client, "reset")
        refused = await call_error(client, "get_obs", camera="top", depth=True)
        plain = await client.call_tool("get_obs", {"camera": "top"})
    assert "no depth cameras: call get_obs without depth and pixels" in refused and len(plain.content) == 2
    done = subprocess.run(
        faea_command("serve", "--benchmark", "fake", "--task", "reach", "--observation", "vision"),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "no depth cameras" in done.stderr
