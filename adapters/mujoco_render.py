"""Offscreen MuJoCo frames for any adapter built on MuJoCo (MetaWorld, robosuite, LIBERO).

One `mujoco.Renderer` per frame size, created on first use. Shadows, reflections and MSAA are off:
on Mesa's CPU renderer they cost about 10x (70-140 ms against ~10 ms a 224x224 frame), and
nothing an agent needs to see depends on them. The caller sets MUJOCO_GL before importing MuJoCo.

Depth images come from the same renderer (`Renderer.enable_depth_rendering`: metres along the
camera's optical axis), and `camera_model` gives the pinhole model of a camera's image from the
camera's vertical field of view (`model.cam_fovy`; MuJoCo's pixels are square) and its current
pose (`data.cam_xpos`, `data.cam_xmat`: a MuJoCo camera looks along its -z axis, y up).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from faea.adapters.errors import SimulatorError
from faea.adapters.sensing import MAX_DEPTH, CameraModel

# MuJoCo camera axes (x right, y up, looking along -z) to OpenCV's (x right, y down, z forward).
_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


class FrameRenderer:
    def __init__(self, model: Any) -> None:
        self._model = model
        self._renderers: dict[tuple[int, int], Any] = {}

    def _renderer(self, data: Any, camera: str, width: int, height: int) -> Any:
        import mujoco

        renderer = self._renderers.get((width, height))
        if renderer is None:
            model = self._model
            model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
            model.vis.global_.offheight = max(model.vis.global_.offheight, height)
            model.vis.quality.offsamples = 0
            renderer = mujoco.Renderer(model, height=height, width=width)
            self._renderers[(width, height)] = renderer
        renderer.update_scene(data, camera=camera)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        return renderer

    def render(self, data: Any, camera: str, width: int, height: int) -> np.ndarray:
        """An (height, width, 3) uint8 frame of `camera`, as MuJoCo draws it (row 0 at the top)."""
        return np.ascontiguousarray(self._renderer(data, camera, width, height).render())

    def depth(self, data: Any, camera: str, width: int, height: int) -> np.ndarray:
        """An (height, width) float32 depth image of `camera` (metres along its optical axis; 0: nothing)."""
        renderer = self._renderer(data, camera, width, height)
        renderer.enable_depth_rendering()
        try:
            depth = np.array(renderer.render(), dtype=np.float32)
        finally:
            renderer.disable_depth_rendering()
        far = float(self._model.vis.map.zfar * self._model.stat.extent)
        depth[(depth >= 0.999 * far) | (depth > MAX_DEPTH)] = 0.0
        return depth

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()


def camera_model(model: Any, data: Any, camera: str, width: int, height: int) -> CameraModel:
    """The pinhole model of `camera`'s image at this size, as `FrameRenderer` draws it."""
    cam = int(model.camera(camera).id)
    if np.any(model.cam_sensorsize[cam]):
        raise SimulatorError(f"camera {camera!r} sets a sensor size; only fovy cameras have a camera model here")
    focal = 0.5 * height / math.tan(math.radians(float(model.cam_fovy[cam])) / 2)
    intrinsics = np.array([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]])
    camera_to_world = data.cam_xmat[cam].reshape(3, 3) @ _MUJOCO_TO_OPENCV
    extrinsics = np.eye(4)
    extrinsics[:3, :3] = camera_to_world.T
    extrinsics[:3, 3] = -camera_to_world.T @ data.cam_xpos[cam]
    return CameraModel(width, height, intrinsics, extrinsics)
