"""Every adapter with depth cameras: a known object's pixel back-projects to within 1 cm of it.

The object's top-face centre (from the privileged state and its box) is projected with the
adapter's camera model, the depth image is read at that pixel and the pixel is back-projected:
the images and the matrices must describe the same camera for that to land on the object. The
objects are box-shaped (a round can's mesh is not its collision box), and visible from the cameras.
"""

from __future__ import annotations

import numpy as np
import pytest

from faea.adapters.registry import get_benchmark
from faea.adapters.sensing import DepthCameras
from faea.contract.rotations import rpy_to_matrix
from tests.conftest import import_or_skip

CASES = [
    ("metaworld", "pick-place-v3", "object", ("corner", "corner3", "gripperPOV")),
    ("robosuite", "Lift", "cube", ("frontview", "agentview", "robot0_eye_in_hand")),
    ("libero", "libero_object/0", "butter_1", ("agentview", "frontview", "robot0_eye_in_hand")),
    ("maniskill", "PickCube-v1", "cube", ("render_camera", "base_camera")),
]


def _available(benchmark: str) -> None:
    if benchmark in ("libero", "robosuite"):
        import_or_skip("robosuite", "robosuite and LIBERO (faea[libero]) are not installed")
    if benchmark == "maniskill":
        from tests.adapters.test_maniskill import require_maniskill

        require_maniskill()


@pytest.mark.parametrize(("benchmark", "task", "name", "cameras"), CASES)
def test_a_known_object_back_projects_within_1_cm(benchmark: str, task: str, name: str, cameras: tuple):
    _available(benchmark)
    adapter = get_benchmark(benchmark).make(task)
    try:
        assert isinstance(adapter, DepthCameras)
        adapter.reset(1)
        state, box = adapter.state(), adapter.scene()["geometry"]["objects"][name]
        rotation = rpy_to_matrix(state.get(f"{name}_rpy", [0, 0, 0]))
        top = np.asarray(state[f"{name}_pos"]) + rotation @ np.add(box["center"], [0, 0, box["size"][2]])
        for camera in cameras:
            for width, height in ((224, 224), (320, 240)):
                model = adapter.camera_model(camera, width, height)
                u, v, _ = model.project(top)
                depth = adapter.render_depth(camera, width, height)
                assert depth.shape == (height, width) and depth.dtype == np.float32
                column, row = round(u), round(v)
                assert 0 <= column < width and 0 <= row < height, f"{camera}: the object is out of view"
                seen = model.back_project(column, row, float(depth[row, column]))
                assert np.linalg.norm(seen - top) < 0.01, (camera, width, height, seen, top)
    finally:
        adapter.close()
