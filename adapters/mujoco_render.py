"""Offscreen MuJoCo frames for any adapter built on MuJoCo (MetaWorld, robosuite, LIBERO).

One `mujoco.Renderer` per frame size, created on first use. Shadows, reflections and MSAA are off:
on Mesa's CPU renderer they cost about 10x (70-140 ms against ~10 ms a 224x224 frame), and
nothing an agent needs to see depends on them. The caller sets MUJOCO_GL before importing MuJoCo.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class FrameRenderer:
    def __init__(self, model: Any) -> None:
        self._model = model
        self._renderers: dict[tuple[int, int], Any] = {}

    def render(self, data: Any, camera: str, width: int, height: int) -> np.ndarray:
        """An (height, width, 3) uint8 frame of `camera`, as MuJoCo draws it (row 0 at the top)."""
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
        return np.ascontiguousarray(renderer.render())

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
