"""Lifting an object out from under an open drawer: a little up, out sideways, then up.

A drawer slides out over the table in front of its cabinet. An object standing there, below it, is
still reached from above, but lifted straight up it meets the drawer's bottom and is wiped out of
the fingers (a bowl under the end of an opened drawer, its rim a few centimetres below the drawer's
floor, was knocked out of the hand so). So a lift that starts under a drawer first rises `UNDER_RISE`, clear of the table and of
anything flat, slides out the shortest way from under it, then goes up.

Where a drawer reaches follows from the tools: the goal region inside it (its box, from the geometry,
where the state has it now) and its handle (at reset, moved along the slide by the travel since).
(This module reads the joints itself: `articulation` builds on `skills`, which lifts through here.)
"""

from __future__ import annotations

import numpy as np

from faea.skills.constants import GRIP_WIDTH
from faea.skills.world import World

DRAWER_WALL = 0.02  # a drawer's sides and front stand this far outside the region inside it
UNDER_RISE = 0.04  # a lift from under a drawer first rises this much ...
OUT_MARGIN = 0.015  # ... then slides until the object is this far out from under it

Footprint = tuple[np.ndarray, np.ndarray]  # an xy box: low corner, high corner


def drawers_overhead(world: World, only: str | None = None) -> list[tuple[Footprint, float, str]]:
    """Each drawer's footprint over the table as it stands now, the height of its floor and its joint:
    from every slide joint whose region the geometry describes (`only`: that region's)."""
    found = []
    joints = world.joints()
    for region, entry in world.regions().items():
        if only is not None and region != only:
            continue
        for name in entry.joints or []:
            slide = joints.get(name)
            if slide is None or slide.type != "slide" or slide.handle_pos is None or slide.axis is None:
                continue
            if f"{region}_pos" not in world.state or f"{name}_qpos" not in world.state:
                continue
            center = np.asarray(world.state[f"{region}_pos"], dtype=float)
            half = np.asarray(entry.size or (0.02, 0.02, 0.02), dtype=float)
            travel = float(world.state[f"{name}_qpos"]) - float(world.opening.state[f"{name}_qpos"])
            handle = np.asarray(slide.handle_pos, dtype=float) + travel * np.asarray(slide.axis, dtype=float)
            low = np.minimum(center[:2] - half[:2], handle[:2]) - DRAWER_WALL
            high = np.maximum(center[:2] + half[:2], handle[:2]) + DRAWER_WALL
            found.append(((low, high), float(center[2] - half[2]), name))
    return found


def footprint(world: World, name: str) -> Footprint:
    corners = world.box(name).corners()[:, :2]
    return corners.min(axis=0), corners.max(axis=0)


def overlap(a: Footprint, b: Footprint) -> bool:
    return bool(np.all(a[0] < b[1]) and np.all(b[0] < a[1]))


def way_out(world: World, name: str) -> np.ndarray | None:
    """The horizontal slide that takes held object `name`, risen `UNDER_RISE`, out from under every
    drawer above it: the shortest along a world axis that keeps it in the workspace and off anything
    standing taller than its raised bottom; None where no drawer is above it (or no way is free)."""
    box = world.box(name)
    own = footprint(world, name)
    above = [area for area, floor, _ in drawers_overhead(world) if box.top < floor and overlap(own, area)]
    if not above:
        return None
    raised_bottom = box.bottom + UNDER_RISE
    blocking = [
        footprint(world, other) for other in world.objects()
        if other != name and world.has(other) and world.box(other).top > raised_bottom
    ]  # fmt: skip
    options = []
    for axis in (0, 1):
        for sign in (-1.0, 1.0):
            offset = np.zeros(2)
            for low, high in above:
                need = (high[axis] - own[0][axis]) if sign > 0 else (own[1][axis] - low[axis])
                offset[axis] = sign * max(abs(offset[axis]), need + OUT_MARGIN)
            options.append(offset)
    for offset in sorted(options, key=lambda o: float(np.linalg.norm(o))):
        moved = (own[0] + offset, own[1] + offset)
        inside = np.all(moved[0] >= world.low[:2]) and np.all(moved[1] <= world.high[:2])
        if inside and not any(overlap(moved, other) for other in blocking + above):
            return np.array([*offset, 0.0])
    return None


def opened_footprint(world: World, region: str) -> tuple[Footprint, float] | None:
    """Where a drawer whose region the goal names will reach over the table once opened (its footprint
    moved along its slide to the middle of its open range) and its floor; None for no such drawer."""
    from faea.skills.articulation import target_qpos  # `articulation` builds on this module's skills

    found = drawers_overhead(world, only=region)
    if not found:
        return None
    (low, high), floor, name = found[0]
    entry = world.joints()[name]
    now = float(world.state[f"{name}_qpos"])
    shift = (target_qpos(entry, "open", now) - now) * np.asarray(entry.axis, dtype=float)[:2]
    return (low + shift, high + shift), floor


HAND_CLEAR = 0.02  # a grasp point this far out from under a drawer's footprint still lets the hand down to it


def in_the_way(world: World, name: str, region: str) -> bool:
    """Whether object `name` stands where the drawer of `region`, opened, will reach over it so far that
    the hand could no longer get down to any of its grasps (each lies under the drawer, or within
    `HAND_CLEAR` of its edge); one it can still get down to is lifted out from under it (`way_out`)."""
    from faea.skills.grasping import grasp_candidates, narrow_grasp  # `grasping` reads the world only

    opened = opened_footprint(world, region)
    if opened is None or not world.has(name):
        return False
    (low, high), floor = opened
    if world.box(name).top >= floor or not overlap(footprint(world, name), (low, high)):
        return False
    grasps = grasp_candidates(world, name) if world.box(name).horizontal_extents()[3] * 2 > GRIP_WIDTH else []
    points = [g.point[:2] for g in grasps] or [narrow_grasp(world, name).point[:2]]
    return all(np.all(p > low - HAND_CLEAR) and np.all(p < high + HAND_CLEAR) for p in points)
