"""ManiSkill's cameras and contacts for the optional capabilities (`faea.adapters.sensing`).

Depth comes from a camera's position texture (camera-space, OpenGL axes: -z forward), sampled
to the requested size the way `ManiSkillAdapter.render` samples RGB (nearest native pixel), and
the camera model from ManiSkill's own parameters (``intrinsic_cv``, ``extrinsic_cv``) scaled to
that size. Human render cameras show the goal markers `render` shows; sensors hide them.
Contact forces are SAPIEN's contact impulses over the time step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.adapters.sensing import MAX_DEPTH, CameraModel, Contact
from faea.contract.errors import SimulatorError


def _numpy(value: Any) -> np.ndarray:
    return np.asarray(value.cpu().numpy() if hasattr(value, "cpu") else value, dtype=np.float64)


def sample(native: int, size: int) -> np.ndarray:
    """The native row (or column) each of `size` output pixels takes: the nearest one."""
    return ((np.arange(size) + 0.5) * native / size).astype(int)


def camera(sim: Any, name: str) -> tuple[Any, bool]:
    """ManiSkill's camera object, and whether it is a human render camera (goal markers shown)."""
    scene = sim.scene
    if name in scene.human_render_cameras:
        return scene.human_render_cameras[name], True
    if name in scene.sensors:
        return scene.sensors[name], False
    valid = ", ".join([*scene.human_render_cameras, *scene.sensors])
    raise SimulatorError(f"unknown camera {name!r}; valid cameras: {valid}")


def render_depth(sim: Any, name: str, width: int, height: int) -> np.ndarray:
    """(height, width) float32 metres along the optical axis; 0 where nothing is in range."""
    cam, human = camera(sim, name)
    if human:  # as `render` shows them: goal markers on human cameras only
        for obj in sim._hidden_objects:
            obj.show_visual()
    sim.scene.update_render(update_sensors=not human, update_human_render_cameras=human)
    cam.capture()
    for obj in sim._hidden_objects:
        obj.hide_visual()
    raw = cam.get_obs(rgb=False, depth=True, position=False, segmentation=False, apply_texture_transforms=False)
    if "PositionSegmentation" in raw:  # the minimal shader: int16 millimetres, actor id 0 = nothing
        texture = _numpy(raw["PositionSegmentation"])[0]
        depth = np.where(texture[..., 3] > 0, -texture[..., 2] / 1000.0, 0.0)
    else:  # the default shader: float metres
        depth = -_numpy(raw["Position"])[0][..., 2]
    depth[(depth <= 0.0) | (depth > MAX_DEPTH)] = 0.0
    rows, cols = sample(depth.shape[0], height), sample(depth.shape[1], width)
    return np.ascontiguousarray(depth[rows][:, cols], dtype=np.float32)


def camera_model(sim: Any, name: str, width: int, height: int) -> CameraModel:
    cam, _ = camera(sim, name)
    params = cam.get_params()
    intrinsics = _numpy(params["intrinsic_cv"])[0]
    sx, sy = width / int(cam.config.width), height / int(cam.config.height)
    # `sample` takes native pixel floor((j + 0.5) * native / size): scale about the pixel edges.
    scaled = intrinsics.copy()
    scaled[0, 0], scaled[1, 1] = intrinsics[0, 0] * sx, intrinsics[1, 1] * sy
    scaled[0, 2], scaled[1, 2] = (intrinsics[0, 2] + 0.5) * sx - 0.5, (intrinsics[1, 2] + 0.5) * sy - 0.5
    extrinsics = np.eye(4)
    extrinsics[:3, :] = _numpy(params["extrinsic_cv"])[0]
    return CameraModel(width, height, scaled, extrinsics)


def robot_contact_forces(sim: Any) -> list[Contact]:
    """Actors touching the robot's links: the net force on the robot (N: summed impulse / time step).

    SAPIEN's contact impulse acts on the contact's first body (its opposite on the second). Static
    and kinematic actors (the table, the ground, a fixed box) count as static.
    """
    robot = {link.name for link in sim.agent.robot.get_links()}
    dt = float(sim.scene.timestep)
    totals: dict[str, np.ndarray] = {}
    static: dict[str, bool] = {}
    for contact in sim.scene.get_contacts():
        names = [body.entity.name for body in contact.bodies]
        if (names[0] in robot) == (names[1] in robot):
            continue
        side = 1 if names[0] in robot else 0  # the other actor's index
        impulse = sum((np.asarray(point.impulse, dtype=np.float64) for point in contact.points), np.zeros(3))
        on_robot = impulse if side == 1 else -impulse
        totals[names[side]] = totals.get(names[side], np.zeros(3)) + on_robot / dt
        static[names[side]] = _is_static(contact.bodies[side])
    return [Contact(name, float(np.linalg.norm(total)), static[name]) for name, total in totals.items()]


def _is_static(body: Any) -> bool:
    import sapien

    if isinstance(body, sapien.physx.PhysxRigidStaticComponent):
        return True
    return bool(getattr(body, "kinematic", False))
