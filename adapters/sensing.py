"""Optional adapter capabilities beyond `faea.adapters.base.Adapter`: depth cameras and contact forces.

An adapter offers a capability by having its methods; callers check with `depth_cameras` /
`contact_sensing`, which raise `CapabilityError` (what is missing, where it exists) instead of
an AttributeError deep in a worker.

* **Depth cameras** (vision-only mode, `docs/robustness.md`): a depth image of a camera, as the
  RGB image of the same camera and size is returned (MetaWorld's corner cameras are turned 180°:
  so are their depth images and matrices), and the pinhole model of that image.
* **Contact sensing** (the safety supervisor): for each body touching the robot, the net force it
  exerts on the robot and whether it is welded to the world (the table, a wall, a cabinet's frame).
  The *net* force, summed as vectors over the body's contact points, is what a wrist force sensor
  reads: a grasped object squeezed between the fingers pushes both ways and nets out, a hand
  pressed into the table does not.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from faea.contract.errors import FaeaError

# Depth beyond this is "nothing there" (the sky of a MuJoCo scene, a far plane).
MAX_DEPTH = 10.0


class CapabilityError(FaeaError):
    """An adapter lacks an optional capability the caller needs; the message says which have it."""


@dataclass(frozen=True)
class CameraModel:
    """The pinhole model of one image as returned (width x height pixels).

    OpenCV conventions: pixel (u, v) is column u, row v, row 0 at the top, integer coordinates at
    pixel centres; the camera frame has x to the right of the image, y down, z forward (the
    viewing direction). A point p (world, metres) is seen at ``K @ (R p + t)`` (divided by its
    z); `extrinsics` is the 4x4 world-to-camera matrix ``[[R, t], [0, 1]]``.
    """

    width: int
    height: int
    intrinsics: np.ndarray  # 3x3 K
    extrinsics: np.ndarray  # 4x4 world -> camera

    @property
    def position(self) -> np.ndarray:
        """The camera centre in the world frame (metres)."""
        rotation, translation = self.extrinsics[:3, :3], self.extrinsics[:3, 3]
        return -rotation.T @ translation

    def back_project(self, u: float, v: float, depth: float) -> np.ndarray:
        """The world point (metres) seen at pixel (u, v) at `depth` metres along the optical axis."""
        ray = np.linalg.solve(self.intrinsics, np.array([u, v, 1.0]))
        camera_point = ray * depth
        rotation, translation = self.extrinsics[:3, :3], self.extrinsics[:3, 3]
        return rotation.T @ (camera_point - translation)

    def project(self, point: np.ndarray) -> tuple[float, float, float]:
        """Pixel (u, v) and depth (metres) of a world point."""
        rotation, translation = self.extrinsics[:3, :3], self.extrinsics[:3, 3]
        camera_point = rotation @ np.asarray(point, dtype=np.float64) + translation
        u, v, w = self.intrinsics @ camera_point
        return float(u / w), float(v / w), float(camera_point[2])

    def describe(self) -> dict[str, Any]:
        """JSON for the model: K, the world-to-camera matrix, the camera centre."""
        return {
            "width": self.width,
            "height": self.height,
            "intrinsics": np.round(self.intrinsics, 3).tolist(),
            "extrinsics": (np.round(self.extrinsics, 5) + 0.0).tolist(),
            "position": (np.round(self.position, 4) + 0.0).tolist(),
            "convention": (
                "OpenCV pinhole: pixel [u, v] = column, row (row 0 at the top); camera x right, y down, z forward; "
                "p_camera = extrinsics @ [p_world, 1]; [u, v, 1] ~ intrinsics @ p_camera; depth is p_camera z in metres"
            ),
        }


def flipped(model: CameraModel) -> CameraModel:
    """The model of the same image turned 180° (u -> width-1-u, v -> height-1-v)."""
    turn = np.diag([-1.0, -1.0, 1.0, 1.0])  # camera x and y reversed, z kept
    intrinsics = model.intrinsics.copy()
    intrinsics[0, 2] = model.width - 1 - intrinsics[0, 2]
    intrinsics[1, 2] = model.height - 1 - intrinsics[1, 2]
    return CameraModel(model.width, model.height, intrinsics, turn @ model.extrinsics)


@dataclass(frozen=True)
class Contact:
    """One body touching the robot: the net force it exerts on the robot's links."""

    body: str  # the object or fixture, by the name its simulator gives its root body or actor
    force: float  # newtons: the norm of the vector sum over its contact points
    static: bool  # welded to the world (table, wall, a cabinet's frame; not a drawer or a door)


@runtime_checkable
class DepthCameras(Protocol):
    def render_depth(self, camera: str, width: int, height: int) -> np.ndarray:
        """Depth (float32, (height, width), metres along the optical axis); 0 where nothing is in range."""

    def camera_model(self, camera: str, width: int, height: int) -> CameraModel:
        """The pinhole model of `camera`'s image at this size, as `render` and `render_depth` return it."""


@runtime_checkable
class ContactSensing(Protocol):
    def robot_contact_forces(self) -> list[Contact]:
        """Every body touching the robot now, with its net force on the robot."""


def depth_cameras(adapter: Any, benchmark: str) -> DepthCameras:
    if not isinstance(adapter, DepthCameras):
        raise CapabilityError(
            f"{benchmark} has no depth cameras, so it cannot run in vision mode (--observation vision); "
            "metaworld, libero, robosuite and maniskill have them. Use --observation state here."
        )
    return adapter


def contact_sensing(adapter: Any, benchmark: str) -> ContactSensing:
    if not isinstance(adapter, ContactSensing):
        raise CapabilityError(
            f"{benchmark} reports no contact forces, so the safety supervisor cannot check force or collision "
            "limits on it; leave them out of --safety (the speed limit works everywhere)."
        )
    return adapter
