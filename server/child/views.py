"""What `get_obs` with a camera returns, read in the child from the simulator it leaves as it was."""

from __future__ import annotations

import numpy as np

from faea.adapters.base import Adapter
from faea.adapters.sensing import DepthCameras
from faea.contract.errors import SimulatorError
from faea.server import protocol
from faea.server.images import encode_depth_png, encode_png


def camera_view(adapter: Adapter, request: protocol.View, benchmark: str | None) -> protocol.ViewReply:
    """The image, and where the adapter has depth cameras its camera model, depth and the asked pixels'
    depth and world points (metres, the world frame)."""
    image = adapter.render(request.camera, request.width, request.height)
    png = protocol.PngImage(encode_png(image), request.width, request.height)
    if not isinstance(adapter, DepthCameras):
        if request.depth or request.pixels:
            raise SimulatorError(
                f"{benchmark or 'this simulator'} has no depth cameras: get_obs cannot return depth "
                "or pixel positions here; call get_obs without depth and pixels"
            )
        return protocol.ViewReply(png, None, None, [])
    model = adapter.camera_model(request.camera, request.width, request.height)
    depth = (
        adapter.render_depth(request.camera, request.width, request.height)
        if (request.depth or request.pixels)
        else None
    )
    points = []
    for u, v in request.pixels:
        if not (0 <= u < request.width and 0 <= v < request.height):
            raise SimulatorError(
                f"pixel [{u}, {v}] is outside the {request.width}x{request.height} image; "
                f"give [column, row] with column 0..{request.width - 1} and row 0..{request.height - 1}"
            )
        assert depth is not None
        d = float(depth[v, u])
        point = {"pixel": [u, v], "depth": round(d, 4)}
        if d > 0:
            point["world"] = (np.round(model.back_project(u, v, d), 4) + 0.0).tolist()
        points.append(point)
    depth_png = None
    if request.depth and depth is not None:
        depth_png = protocol.PngImage(encode_depth_png(depth), request.width, request.height)
    return protocol.ViewReply(png, depth_png, model.describe(), points)
