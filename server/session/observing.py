"""What `get_obs` asks the simulator for a camera: an RGB image, or (where the benchmark has depth cameras,
and depth or pixels are asked for, or the session is vision-only) a `View` with depth and the camera's
pinhole model."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

from faea.contract.errors import FaeaError
from faea.server import protocol
from faea.server.observation import VISION_NOTE, view_fields


class NoDepthCameras(FaeaError):
    """Depth or pixels were asked of a benchmark without depth cameras."""


@dataclass(frozen=True)
class CameraView:
    """One camera's picture as `get_obs` asks for it; `depth` None: the observation mode's default."""

    camera: str
    width: int
    height: int
    depth: bool | None = None
    pixels: tuple[tuple[int, int], ...] = ()
    raw: bool = False  # an RGB image's pixels as an array (`protocol.RawImage`), not a PNG

    async def take(
        self, call: Callable[[protocol.Request], Awaitable[Any]], info: protocol.WorkerInfo, config: Any
    ) -> tuple[dict[str, Any], list[Any]]:
        """The result's camera fields and its images, by `call` (the session's call to its simulator)."""
        vision = config.observation == "vision"
        want_depth = vision if self.depth is None else self.depth
        if not info.depth_cameras and (want_depth or self.pixels):
            raise NoDepthCameras(
                f"{config.benchmark} has no depth cameras: call get_obs without depth and pixels "
                "(metaworld, libero, robosuite and maniskill have them)"
            )
        if not info.depth_cameras or not (vision or want_depth or self.pixels):
            return {}, [await call(protocol.Render(self.camera, self.width, self.height, self.raw))]
        request = protocol.View(self.camera, self.width, self.height, depth=want_depth, pixels=self.pixels)
        view: protocol.ViewReply = await call(request)
        return view_fields(self.camera, view), [view.image] + ([view.depth] if view.depth is not None else [])


def reset_result(
    info: protocol.WorkerInfo,
    task: str,
    try_index: int,
    seed: int,
    tries_left: int | None,
    reply: protocol.ResetReply,
    state: dict[str, Any],
    config: Any,
) -> dict[str, Any]:
    """What `reset` tells the model of its new try: the task, the action, the cameras, the scene and
    `state` (the simulator's, as the tools show it)."""
    opening = {
        "try": try_index,
        "task": task,
        "instruction": info.task.instruction,
        "seed": seed,
        "action": info.action_spec.describe(),
        "cameras": list(info.cameras),
        "tries_left": tries_left,
        **reply.scene,
        "state": state,
    }
    if config.observation == "vision":
        opening["observation"] = VISION_NOTE
    if reply.settle_steps:
        opening["settled_after_steps"] = reply.settle_steps
    return opening
