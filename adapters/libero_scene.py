"""LIBERO scene geometry for `reset`: where a joint's handle is, how to grip a knob, and each
joint's and goal region's description, read from MuJoCo and LIBERO's object properties."""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.adapters.base import rounded


def handle_position(model: Any, data: Any, joint: int, slide: bool) -> np.ndarray | None:
    """Where to take hold of the part a joint moves: its geoms named like a handle; else the collision
    geom of the moving part that sticks out furthest along a slide's axis (a drawer front) or from a
    hinge's axis (a door's free edge, a knob's rim)."""
    from faea.adapters.mujoco_geometry import subtree_bodies

    body = int(model.jnt_bodyid[joint])
    bodies = set(subtree_bodies(model, body))
    geoms = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in bodies]
    named = [g for g in geoms if "handle" in (model.geom(g).name or "").lower()]
    if named:
        return np.mean([data.geom_xpos[g] for g in named], axis=0)
    colliding = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
    if not colliding:
        return None
    axis, anchor = np.asarray(data.xaxis[joint]), np.asarray(data.xanchor[joint])
    offsets = [np.asarray(data.geom_xpos[g]) - (data.xpos[body] if slide else anchor) for g in colliding]
    reach = [abs(float(np.dot(o, axis))) if slide else float(np.linalg.norm(np.cross(axis, o))) for o in offsets]
    return np.asarray(data.geom_xpos[colliding[int(np.argmax(reach))]], dtype=np.float64)


_CORNER_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)


def box_corners(model: Any, data: Any, geom: int) -> np.ndarray:
    """The eight world-frame corners of a geom's own bounding box (its local AABB, turned as the geom is)."""
    center, half = np.asarray(model.geom_aabb[geom][:3]), np.asarray(model.geom_aabb[geom][3:])
    rotation = np.asarray(data.geom_xmat[geom]).reshape(3, 3)
    return np.asarray(data.geom_xpos[geom]) + (center + _CORNER_SIGNS * half) @ rotation.T


def grip_of(model: Any, data: Any, joint: int) -> dict[str, Any]:
    """For a hinge's moving part: its highest point (``top``, world z) and, where its topmost parts
    are elongated (a knob's bar), their horizontal direction (``bar``): what a hand grips to turn it.

    Both come from the geoms' bounding boxes turned into the world frame: a knob's geoms are often
    boxes lying on their side, whose own z half-extent is not their height.
    """
    from faea.adapters.mujoco_geometry import subtree_bodies

    bodies = set(subtree_bodies(model, int(model.jnt_bodyid[joint])))
    corners = {
        g: box_corners(model, data, g) for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in bodies and (model.geom_contype[g] or model.geom_conaffinity[g])
    }  # fmt: skip
    if not corners:
        return {}
    tops = {g: float(points[:, 2].max()) for g, points in corners.items()}
    top = max(tops.values())
    # The parts within 8 mm of the top are what the fingers close on; their footprint's long axis
    # is the bar, where it is clearly longer than wide (a round or square knob has none).
    footprint = np.concatenate([points[:, :2] for g, points in corners.items() if tops[g] > top - 0.008])
    grip: dict[str, Any] = {"top": round(top, 3)}
    _, values, axes = np.linalg.svd(footprint - footprint.mean(axis=0), full_matrices=False)
    if values[0] > 1.5 * values[1]:
        grip["bar"] = rounded([*axes[0], 0.0])
    return grip


# Each range LIBERO names for a joint, and the object's method that LIBERO's predicate calls to test it
# (libero/envs/objects/articulated_objects.py).
RANGE_CHECKS = {
    "open": ("default_open_ranges", "is_open"),
    "closed": ("default_close_ranges", "is_close"),
    "on": ("default_turnon_ranges", "turn_on"),
    "off": ("default_turnoff_ranges", "turn_off"),
}


def checked_range(obj: Any, label: str, stated: list[float]) -> list[float | None]:
    """The range `label` as LIBERO's check tests it, with None for a side the check leaves open.

    The checks are mostly one-sided thresholds at one end of the stated range: a microwave counts as
    closed for any angle above -0.005 rad, even pressed past its joint limit, and a stove as off only
    below 0, not at it. Rather than restate each class's rule, ask the object's own check about angles
    well outside either end (the stove's checks also flip a burner marker, which is put back).
    """
    check = getattr(obj, RANGE_CHECKS[label][1], None)
    low, high = stated
    if check is None:
        return [low, high]
    markers = getattr(obj, "object_properties", {}).get("vis_site_names")
    saved = dict(markers) if isinstance(markers, dict) else None
    margin = max(high - low, 0.0) + 1.0
    try:
        below, above = bool(check(low - margin)), bool(check(high + margin))
    except Exception:  # a class without its own check (the base class raises): keep the stated range
        return [low, high]
    finally:
        if saved is not None:
            markers.clear()
            markers.update(saved)
    return [None if below else low, None if above else high]


def joint_description(env: Any, model: Any, data: Any, owners: list[str], name: str) -> dict[str, Any]:
    """A joint's kind, range, the ranges LIBERO calls open/closed or on/off, its axis and handle
    (`owners`: the scene's object and fixture names, one of which the joint's name starts with)."""
    import mujoco

    joint = model.joint(name)
    owner = next((o for o in sorted(owners, key=len, reverse=True) if name.startswith(o)), "")
    slide = model.jnt_type[joint.id] == mujoco.mjtJoint.mjJNT_SLIDE
    entry: dict[str, Any] = {"of": owner, "type": "slide" if slide else "hinge", "unit": "m" if slide else "rad"}
    if model.jnt_limited[joint.id]:
        entry["range"] = rounded(model.jnt_range[joint.id])
    obj = env.get_object(owner)
    properties = getattr(obj, "object_properties", {}).get("articulation", {})
    ranges = {}
    for label, (key, _) in RANGE_CHECKS.items():
        if properties.get(key):
            ranges[label] = sorted(float(v) for v in properties[key])
            entry[label] = [None if v is None else rounded(v) for v in checked_range(obj, label, ranges[label])]
    axis, anchor = np.asarray(data.xaxis[joint.id]), np.asarray(data.xanchor[joint.id])
    entry["axis"] = rounded(axis)  # slide: +qpos moves along it; hinge: +qpos turns about it (right hand)
    if not slide:
        entry["anchor"] = rounded(anchor)
    if not slide:
        entry.update(grip_of(model, data, joint.id))
    handle = handle_position(model, data, joint.id, slide)
    if handle is not None:
        entry["handle_pos"] = rounded(handle)
        active, rest = ("open", "closed") if "open" in ranges else ("on", "off")
        if active in ranges and rest in ranges:
            sign = 1.0 if np.mean(ranges[active]) > np.mean(ranges[rest]) else -1.0
            direction = axis if slide else np.cross(axis, handle - anchor)
            norm = float(np.linalg.norm(direction))
            if norm > 1e-9:  # where the handle goes when the joint moves toward `active`
                entry[f"{active}_direction"] = rounded(sign * direction / norm)
    return entry


def region_description(env: Any, site: str) -> dict[str, Any]:
    """A goal region's half-extents in the world frame, as LIBERO's containment check uses them."""
    region = env.object_sites_dict[site]
    rotation = env.sim.data.get_site_xmat(site)
    size = getattr(region, "size", None)
    if size is None:
        return {}
    entry: dict[str, Any] = {"size": rounded(np.abs(rotation @ np.asarray(size, dtype=np.float64)))}
    if getattr(region, "parent_name", None):
        entry["of"] = region.parent_name
    if getattr(region, "joints", None):
        entry["joints"] = list(region.joints)  # Open/Close on a region test these joints
    return entry
