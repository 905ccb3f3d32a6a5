"""Geometry from a MuJoCo model, for the scene description `reset` returns (MetaWorld, robosuite, LIBERO).

An object's size is the bounding box of its collision geoms (all of its body subtree, so a
drawer's box includes its front), expressed in the object's own body frame: half-extents, and
the box centre relative to the body origin (a LIBERO body origin often sits at the object's base,
so the centre says where its middle is). Visual-only geoms are used only when an object has no
collision geom at all.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

import numpy as np

from faea.adapters.base import rounded
from faea.adapters.sensing import Contact

_CORNERS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))


def subtree_bodies(model: Any, root: int) -> list[int]:
    """`root` and every body below it."""
    bodies = [root]
    for body in range(root + 1, model.nbody):
        parent = int(model.body_parentid[body])
        if parent in bodies and body not in bodies:
            bodies.append(body)
    return bodies


def _geoms(model: Any, bodies: list[int]) -> list[int]:
    inside = set(bodies)
    geoms = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in inside]
    colliding = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
    return colliding or geoms


def body_box(model: Any, root: int, data: Any = None) -> dict[str, Any]:
    """``{"size": half-extents, "center": box centre}`` of a body's subtree, in the body's frame (metres).

    Uses the current pose (`data`) when given, so articulated parts count where they are; without
    `data` only the root body's own geoms are measured (their frames are fixed to it).
    """
    if data is None:
        geoms = _geoms(model, [root])
        points = [_geom_corners_local(model, g) for g in geoms]
    else:
        geoms = _geoms(model, subtree_bodies(model, root))
        origin, rotation = data.xpos[root], data.xmat[root].reshape(3, 3)
        points = [(_geom_corners_world(model, data, g) - origin) @ rotation for g in geoms]
    if not points:
        return {"size": [0.0, 0.0, 0.0], "center": [0.0, 0.0, 0.0]}
    corners = np.concatenate(points)
    low, high = corners.min(axis=0), corners.max(axis=0)
    return {"size": rounded((high - low) / 2), "center": rounded((high + low) / 2)}


def part_box(model: Any, data: Any, point: Any, rotation: Any, skip: set[int]) -> dict[str, Any]:
    """``{"size", "center"}`` of the part a point lies on (a handle, a button, a plate: the geom nearest the
    point, of a body not in `skip`), in the frame at `point` with `rotation` (metres)."""
    geom = nearest_geom(model, data, point, skip)
    if geom is None:
        return {"size": [0.0, 0.0, 0.0], "center": [0.0, 0.0, 0.0]}
    return _box_in_frame(_geom_corners_world(model, data, geom), np.asarray(point, dtype=np.float64), rotation)


def nearest_geom(model: Any, data: Any, point: Any, skip: set[int]) -> int | None:
    """The colliding geom nearest `point` (its box's distance; the smaller of two that hold it) of a body
    not in `skip`."""
    point = np.asarray(point, dtype=np.float64)
    best: tuple[float, float, int] | None = None
    for geom in range(model.ngeom):
        if int(model.geom_bodyid[geom]) in skip or (
            model.geom_contype[geom] == 0 and model.geom_conaffinity[geom] == 0
        ):
            continue
        corners = _geom_corners_world(model, data, geom)
        low, high = corners.min(axis=0), corners.max(axis=0)
        gap = float(np.linalg.norm(np.maximum(0.0, np.maximum(low - point, point - high))))
        volume = float(np.prod(high - low))
        if best is None or (gap, volume) < (best[0], best[1]):
            best = (gap, volume, geom)
    return None if best is None else best[2]


def moving_joint(model: Any, body: int) -> int | None:
    """The hinge or slide joint nearest above `body` in the tree (what moves a fixture's part), if any: none
    for a loose body, nor for one that several joints move (a plate that slides both ways is not on one axis)."""
    import mujoco

    movable = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    while body > 0:
        joints = [j for j in range(model.njnt) if int(model.jnt_bodyid[j]) == body]
        if any(model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE for j in joints):
            return None  # a loose body: nothing holds it
        hinged = [j for j in joints if model.jnt_type[j] in movable]
        if hinged:
            return hinged[0] if len(hinged) == 1 else None
        body = int(model.body_parentid[body])
    return None


def joint_entry(model: Any, data: Any, joint: int, owner: str, handle: Any) -> dict[str, Any]:
    """A joint as reset's geometry lists it (`faea.contract.results.JointGeometry`): whose it is, its
    kind, range, world axis (a hinge's anchor too) and the point a goal tests on it (`handle`)."""
    import mujoco

    slide = model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE
    entry: dict[str, Any] = {"of": owner, "type": "slide" if slide else "hinge", "unit": "m" if slide else "rad"}
    if model.jnt_limited[joint]:
        entry["range"] = rounded(model.jnt_range[joint])
    entry["axis"] = rounded(data.xaxis[joint])  # slide: +qpos moves along it; hinge: +qpos turns about it
    if not slide:
        entry["anchor"] = rounded(data.xanchor[joint])
    entry["handle_pos"] = rounded(handle)
    return entry


def subtree_box_at(model: Any, data: Any, root: int, point: Any, rotation: Any) -> dict[str, Any]:
    """``{"size", "center"}`` of a body's subtree in the frame at `point` with `rotation` (metres): the
    box of an object whose reported position is not its body's origin (a nut reported by its handle)."""
    geoms = _geoms(model, subtree_bodies(model, root))
    if not geoms:
        return {"size": [0.0, 0.0, 0.0], "center": [0.0, 0.0, 0.0]}
    corners = np.concatenate([_geom_corners_world(model, data, g) for g in geoms])
    return _box_in_frame(corners, np.asarray(point, dtype=np.float64), rotation)


def _box_in_frame(corners: np.ndarray, point: np.ndarray, rotation: Any) -> dict[str, Any]:
    local = (corners - point) @ np.asarray(rotation, dtype=np.float64)
    low, high = local.min(axis=0), local.max(axis=0)
    return {"size": rounded((high - low) / 2), "center": rounded((high + low) / 2)}


def _geom_box(model: Any, geom: int) -> tuple[np.ndarray, np.ndarray]:
    aabb = np.asarray(model.geom_aabb[geom], dtype=np.float64)
    return aabb[:3], aabb[3:]


def _geom_corners_world(model: Any, data: Any, geom: int) -> np.ndarray:
    center, half = _geom_box(model, geom)
    local = center + _CORNERS * half
    return local @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom]


def _geom_corners_local(model: Any, geom: int) -> np.ndarray:
    import mujoco

    center, half = _geom_box(model, geom)
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
    local = center + _CORNERS * half
    return local @ rotation.reshape(3, 3).T + model.geom_pos[geom]


def body_speed(model: Any, data: Any, body: int) -> float:
    """The linear speed (m/s) of a body's origin, in the world frame."""
    import mujoco

    velocity = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
    return float(np.linalg.norm(velocity[3:]))


def body_name(model: Any, body: int) -> str:
    """A body as contacts name it: its root below the world, else its own name; an unnamed body is
    ``world`` (geoms on the world body itself) or ``body <id>`` (MetaWorld's table with a hole)."""
    name = model.body(int(model.body_rootid[body])).name or model.body(body).name
    return name or ("world" if body == 0 else f"body {body}")


def _robot_touches(model: Any, data: Any, robot_bodies: set[int]) -> Iterator[tuple[Any, int, bool, np.ndarray]]:
    """Each contact between the robot and another body: (contact, the other body, whether the robot
    is geom2's side, the contact-frame wrench). Contacts within the robot are left out."""
    import mujoco

    wrench = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        first, second = int(model.geom_bodyid[contact.geom1]), int(model.geom_bodyid[contact.geom2])
        if (first in robot_bodies) == (second in robot_bodies):
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        yield contact, second if first in robot_bodies else first, second in robot_bodies, wrench


def robot_contacts(model: Any, data: Any, robot_bodies: set[int]) -> dict[str, float]:
    """Bodies touching the robot, with the total normal force (N) they press on it.

    `robot_bodies` are the robot's own bodies (arm, hand, fingers); contacts among them are left out.
    Each other body is named by its root body below the world (an object or fixture), so a drawer's
    handle counts as the cabinet.
    """
    forces: dict[str, float] = {}
    for _, other, _, wrench in _robot_touches(model, data, robot_bodies):
        name = body_name(model, other)
        forces[name] = forces.get(name, 0.0) + abs(float(wrench[0]))
    return forces


def robot_contact_forces(model: Any, data: Any, robot_bodies: set[int]) -> list[Contact]:
    """Each body touching the robot, with the net force (N) it exerts on the robot, and whether it is static.

    The force is the vector sum over the body's contact points (normal and friction): a grasped
    object squeezed between two fingers nets out, a hand pressed into the table does not. Bodies are
    named as in `robot_contacts` (their root below the world); a body is static when it is welded to
    the world (``body_weldid`` 0: the table, walls, a cabinet's frame; not a drawer on its slide).
    """
    totals: dict[str, np.ndarray] = {}
    static: dict[str, bool] = {}
    for contact, other, robot_is_second, wrench in _robot_touches(model, data, robot_bodies):
        # The contact frame's first row is the normal, from geom1 toward geom2; the force acts on
        # geom2 along it (and on geom1 the opposite way).
        force = contact.frame.reshape(3, 3).T @ wrench[:3]
        on_robot = force if robot_is_second else -force
        name = body_name(model, other)
        totals[name] = totals.get(name, np.zeros(3)) + on_robot
        static[name] = static.get(name, True) and int(model.body_weldid[other]) == 0
    return [Contact(name, float(np.linalg.norm(total)), static[name]) for name, total in totals.items()]
