"""Offscreen MuJoCo frames for any adapter built on MuJoCo (MetaWorld, robosuite, LIBERO).

The geometry is always the benchmark's own: its renderer's visible geom groups (robosuite and
LIBERO hide group 0, their collision meshes; MetaWorld's gymnasium renderer shows groups 0-2, as
MuJoCo does by default), its cameras. Two qualities (`QUALITIES`):

* ``"benchmark"``: the model's own lighting, shadows, reflections and multisampling, as the
  benchmark's renderer draws them: what a dataset export writes, so its frames match the
  benchmark's own camera observations of the same state (tests/adapters/test_render_parity.py);
* ``"interactive"`` (what the agent's images and the videos use): the same scene with shadows,
  reflections and MSAA off, which on Mesa's CPU renderer cost several times the rest.

One `mujoco.Renderer` per frame size and quality, created on first use. Frames are upright (row 0 at
the top, as `mujoco.Renderer` returns them); a dataset's own convention is the exporter's business
(docs/data.md). The caller sets MUJOCO_GL before importing MuJoCo.

Depth images come from the same renderer (`Renderer.enable_depth_rendering`: metres along the
camera's optical axis), and `camera_model` gives the pinhole model of a camera's image from the
camera's vertical field of view (`model.cam_fovy`; MuJoCo's pixels are square) and its current
pose (`data.cam_xpos`, `data.cam_xmat`: a MuJoCo camera looks along its -z axis, y up).

`SceneCameras` puts the three together for one scene, and `MujocoCameras` is the adapters' side of
them: `render`, `render_depth`, `camera_model` and `close`, written once for the three adapters.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from faea.adapters.sensing import MAX_DEPTH, CameraModel, flipped
from faea.contract.errors import SimulatorError

# MuJoCo camera axes (x right, y up, looking along -z) to OpenCV's (x right, y down, z forward).
_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


QUALITIES = ("interactive", "benchmark")


def check_quality(quality: str) -> None:
    if quality not in QUALITIES:
        raise SimulatorError(f"unknown render quality {quality!r}; valid: {', '.join(QUALITIES)}")


class FrameRenderer:
    """Frames of one model; `hidden_groups`: the geom groups the benchmark's own renderer hides."""

    def __init__(self, model: Any, hidden_groups: tuple[int, ...] = ()) -> None:
        import mujoco

        self._model = model
        self._samples = int(model.vis.quality.offsamples)  # the model's own MSAA: the benchmark's quality
        self._option = mujoco.MjvOption()
        for group in hidden_groups:
            self._option.geomgroup[group] = 0
        self._renderers: dict[tuple[int, int, str], Any] = {}

    def _renderer(self, data: Any, camera: str, width: int, height: int, quality: str = "interactive") -> Any:
        import mujoco

        check_quality(quality)
        renderer = self._renderers.get((width, height, quality))
        if renderer is None:
            model = self._model
            model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
            model.vis.global_.offheight = max(model.vis.global_.offheight, height)
            model.vis.quality.offsamples = self._samples if quality == "benchmark" else 0  # read at creation
            renderer = mujoco.Renderer(model, height=height, width=width)
            self._renderers[(width, height, quality)] = renderer
        renderer.update_scene(data, camera=camera, scene_option=self._option)
        if quality == "interactive":
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        return renderer

    def render(self, data: Any, camera: str, width: int, height: int, quality: str = "interactive") -> np.ndarray:
        """An (height, width, 3) uint8 frame of `camera` (row 0 at the top) at `quality`."""
        return np.ascontiguousarray(self._renderer(data, camera, width, height, quality).render())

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


class SceneCameras:
    """The cameras of one MuJoCo scene: colour frames, depth images and pinhole models, one `FrameRenderer`.

    `scene` gives the ``(MjModel, MjData)`` to draw, read at every call (a simulator may hand out new
    wrappers). `hidden_groups`: the geom groups the benchmark's own renderer hides. `turned`: cameras
    mounted upside down in the benchmark's scene (MetaWorld's corner cameras): their images are turned
    180° and their models with them (`sensing.flipped`), so row 0 is always the top of what is seen.
    """

    def __init__(
        self,
        scene: Callable[[], tuple[Any, Any]],
        hidden_groups: tuple[int, ...] = (),
        turned: frozenset[str] = frozenset(),
    ) -> None:
        self._scene = scene
        self._frames = FrameRenderer(scene()[0], hidden_groups)
        self._turned = turned

    def render(self, camera: str, width: int, height: int, quality: str = "interactive") -> np.ndarray:
        """An (height, width, 3) uint8 RGB frame of `camera`, row 0 at the top, at `quality` (`QUALITIES`)."""
        image = self._frames.render(self._scene()[1], camera, width, height, quality)
        return np.ascontiguousarray(image[::-1, ::-1]) if camera in self._turned else image

    def depth(self, camera: str, width: int, height: int) -> np.ndarray:
        """An (height, width) float32 depth image of `camera`: metres along its optical axis, 0 where
        nothing is within `sensing.MAX_DEPTH`; pixel for pixel the frame `render` draws."""
        depth = self._frames.depth(self._scene()[1], camera, width, height)
        return np.ascontiguousarray(depth[::-1, ::-1]) if camera in self._turned else depth

    def camera_model(self, camera: str, width: int, height: int) -> CameraModel:
        """`camera`'s pinhole model at this image size: intrinsics in pixels, extrinsics from the world
        frame (metres) to the camera's OpenCV frame (x right, y down, z forward), as `render` draws it."""
        model = camera_model(*self._scene(), camera, width, height)
        return flipped(model) if camera in self._turned else model

    def close(self) -> None:
        self._frames.close()


class MujocoCameras:
    """An adapter's `render`, `render_depth` and `camera_model` (the `Adapter` contract and
    `sensing.DepthCameras`, with their units and frames as `SceneCameras` gives them), written once.

    The adapter sets `_cameras` and implements `_close_simulator`; `close` frees the renderers first.
    """

    _cameras: SceneCameras

    def render(self, camera: str, width: int, height: int, quality: str = "interactive") -> np.ndarray:
        return self._cameras.render(camera, width, height, quality)

    def render_depth(self, camera: str, width: int, height: int) -> np.ndarray:
        return self._cameras.depth(camera, width, height)

    def camera_model(self, camera: str, width: int, height: int) -> CameraModel:
        return self._cameras.camera_model(camera, width, height)

    def close(self) -> None:
        self._cameras.close()
        self._close_simulator()

    def _close_simulator(self) -> None:
        raise NotImplementedError
