"""Where things go: a placement's target (a region, a goal point, an object, several) as the point the
held object's origin goes to, from reset's geometry and the state now.

A region's centre comes from the state where it moves with its object (``<region>_pos``), else from
its fixed pose; its half-extents from the geometry. Objects that the goal puts on one region each
get their own share of it; an object going onto another rests on its top; onto several, on all.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from faea.contract.goals import PredicateName
from faea.skills.constants import RELEASE_GAP_BOX_SUPPORT
from faea.skills.world import World, reach_along, wrap

SNUG = 0.8  # an object whose long side takes this share of a region's longer side barely fits in it
SPREAD = 0.65  # objects sharing a region go this fraction of its half-extent either side of its centre
ROOM_MARGIN = 0.02  # an origin pulled toward the robot stays this far inside its region's sides
ELONGATED = 1.5  # a footprint this many times longer than wide has a long side to line up
REACH_SLACK = 0.005  # a hand target the reach pulls in by less than this is reached
BESIDE_GAP = 0.01  # an object set down beside another leaves this much between them
Point = Callable[[World], np.ndarray]


def region_box(world: World, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A region's centre (from the state, where it moves with its object) and world half-extents."""
    entry = world.regions()[name]
    size = entry.size if entry.size is not None else (entry.radius or 0.02,) * 3
    return world.pos(name), np.asarray(size, dtype=float)


def is_point(world: World, name: str) -> bool:
    """Whether a target is a goal point (a region given by a radius, or by no size at all)."""
    entry = world.regions().get(name)
    return entry is not None and entry.size is None


def reach_miss(world: World, hand_xy: np.ndarray, z: float | None) -> np.ndarray:
    """How far (xy) the reach pulls a hand target at `hand_xy`, height `z`, in (nothing without a height)."""
    if z is None:
        return np.zeros(2)
    return world.reachable(np.array([*hand_xy[:2], z]))[:2] - hand_xy[:2]


def sharing(world: World, target: str) -> list[str]:
    """The objects the goal puts on or in `target`, in the goal's order."""
    placed = (PredicateName.ON, PredicateName.IN)
    return [p.object for p in world.predicates if p.name in placed and p.target == target and p.object]


def place_target(world: World, relation: str, target: str, obj: str = "") -> tuple[np.ndarray, float]:
    """Where the held object's origin goes (xy) and the height its bottom rests on.

    Objects sharing one region are spread evenly over the middle `SPREAD` of it, along the world
    axis across which the object is narrower.
    """
    if target in world.regions():
        center, half = region_box(world, target)
        others = sharing(world, target)
        if obj in others and len(others) > 1:
            index, count = others.index(obj), len(others)
            box = world.box(obj)
            _, _, short_dir, _ = box.horizontal_extents()
            axis = 0 if abs(short_dir[0]) >= abs(short_dir[1]) else 1
            # A region whose middle is out of reach is filled along its near side (`Place.room`):
            # the objects then go side by side along that side, across the reach's pull.
            pull = reach_miss(world, center[:2], float(center[2] + half[2]) + box.top - box.bottom)
            if float(np.linalg.norm(pull)) >= REACH_SLACK:
                axis = 1 if abs(pull[0]) >= abs(pull[1]) else 0
            center = center.copy()
            center[axis] += (index / (count - 1) - 0.5) * 2 * SPREAD * half[axis]
        if relation == "in":  # LIBERO: the origin inside the region's box (its bottom lowered 1 cm)
            return center, max(float(center[2] - half[2]), world.support_height())
        return center, float(center[2] + half[2])  # On a region: just above its top face
    box = world.box(target)
    return world.pos(target), box.top  # On an object: LIBERO wants the origins within 3 cm


def region_room(world: World, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The xy box inside a region where an object's origin may end, `ROOM_MARGIN` in from its sides."""
    center, half = region_box(world, name)
    inset = np.maximum(half[:2] - ROOM_MARGIN, 0.0)
    return center[:2] - inset, center[:2] + inset


def region_long_side(world: World, name: str) -> np.ndarray | None:
    """The world axis a region is long along, where it is (a slot of a caddy), else None."""
    _, half = region_box(world, name)
    if max(half[0], half[1]) < ELONGATED * min(half[0], half[1]):
        return None
    return np.array([1.0, 0.0, 0.0]) if half[0] > half[1] else np.array([0.0, 1.0, 0.0])


def fills(world: World, name: str, region: str) -> bool:
    """Whether the object's long side takes `SNUG` or more of the region's longer side (a book in a
    caddy's compartment): then a few centimetres off put it on the region's rim."""
    _, half = region_box(world, region)
    _, long_half, _, _ = world.box(name).horizontal_extents()
    return long_half >= SNUG * max(float(half[0]), float(half[1]))


def resting_on(name: str, support: str | list[str]) -> Point:
    """The origin of `name` with its bottom `RELEASE_GAP_BOX_SUPPORT` above the top of `support`
    (several supports: over their middle, on the highest)."""
    supports = [support] if isinstance(support, str) else support

    def where(w: World) -> np.ndarray:
        below = float(w.pos(name)[2]) - w.box(name).bottom
        middle = np.mean([w.pos(s) for s in supports], axis=0)
        top = max(w.box(s).top for s in supports)
        return np.array([*middle[:2], top + below + RELEASE_GAP_BOX_SUPPORT])

    return where


def inside(name: str, container: str, above: float | None, release_dz: float = 0.0) -> Point:
    """The origin of `name` over the container's centre, at the height the goal's thresholds give above
    it (else resting on its top), `RELEASE_GAP_BOX_SUPPORT` higher."""

    def where(w: World) -> np.ndarray:
        base = w.pos(container)
        height = above if above is not None else w.box(container).top - base[2] + w.box(name).half[2]
        return base + np.array([0.0, 0.0, height + RELEASE_GAP_BOX_SUPPORT + release_dz])

    return where


def faces(world: World, anchor: str) -> list[np.ndarray]:
    """The horizontal normals of the anchor's four side faces."""
    axes = world.box(anchor).axes
    normals = [sign * axes[:, i] * np.array([1.0, 1.0, 0.0]) for i in range(3) for sign in (1.0, -1.0)]
    return [n / np.linalg.norm(n) for n in normals if np.linalg.norm(n) > 0.5]


def face_away(world: World, anchor: str, other: str) -> np.ndarray:
    """Of the anchor's four side faces, the normal pointing farthest from `other`."""
    away = world.pos(anchor) - world.pos(other)
    return max(faces(world, anchor), key=lambda n: float(np.dot(n[:2], away[:2])))


def beside(name: str, anchor: str, face: np.ndarray) -> Point:
    """The origin of `name` set down on the anchor's support next to its face `face`, `BESIDE_GAP` apart."""

    def where(w: World) -> np.ndarray:
        spacing = reach_along(w, anchor, face) + reach_along(w, name, face) + BESIDE_GAP
        below = float(w.pos(name)[2]) - w.box(name).bottom
        return np.array(
            [*(w.pos(anchor)[:2] + face[:2] * spacing), w.box(anchor).bottom + below + RELEASE_GAP_BOX_SUPPORT]
        )

    return where


def aside_face(world: World, anchor: str) -> np.ndarray:
    """The face of `anchor` that an object set beside it goes against: away from what the goal puts on
    the two together (so that the one on top is not in the way), else the face toward the robot."""
    for predicate in world.predicates:
        on_both = predicate.name is PredicateName.ON and isinstance(predicate.target, list)
        if on_both and anchor in predicate.target and predicate.object:
            return face_away(world, anchor, predicate.object)
    toward = world.base - world.pos(anchor)
    return max(faces(world, anchor), key=lambda n: float(np.dot(n[:2], toward[:2])))


class AlignYaw:
    """A hand orientation (pointing down) that turns the held object's yaw onto another's (mod 90°).

    Set down `beside` a neighbour (a horizontal direction), the opening fingers must not push it:
    of the four quarter turns that align, the one whose closing axis runs along the shared face.
    """

    def __init__(self, held: str, like: str, beside: np.ndarray | None = None) -> None:
        self.held, self.like, self.beside = held, like, beside

    def __call__(self, world: World) -> list[float] | None:
        held = float(world.state.get(f"{self.held}_rpy", [0, 0, 0])[2])
        like = float(world.state.get(f"{self.like}_rpy", [0, 0, 0])[2])
        turn = (wrap(like - held) + 45.0) % 90.0 - 45.0
        now = world.hand_yaw()

        def cost(t: float) -> float:
            if self.beside is None:
                return abs(t)
            closing = np.radians(now + t + world.closing_offset)
            along = abs(float(np.cos(closing) * self.beside[0] + np.sin(closing) * self.beside[1]))
            return abs(t) + 180.0 * along + (1000.0 if abs(wrap(now + t - world.reset_yaw)) > 120 else 0.0)

        best = min((turn + k * 90.0 for k in (-2, -1, 0, 1, 2)), key=cost)
        return world.down(wrap(now + best))


ASIDE_MARGIN = 0.015  # an object set aside keeps this far from every other object and fixture
ASIDE_STEP = 0.02  # ... on a grid this fine, the nearest free spot to where it stood first


def clear_spot(
    world: World, name: str, avoid: tuple[np.ndarray, np.ndarray], usable: Callable[[np.ndarray], bool] | None = None
) -> np.ndarray | None:
    """Where to set `name` down out of the way: on the table (at the height it stood at reset), its
    footprint `ASIDE_MARGIN` clear of every other object and fixture and of the area `avoid` (an xy
    box), inside the workspace, and `usable` (the way there is free); the nearest such spot to where
    it stands; None where there is none."""
    rested = world.at_reset()
    box = rested.box(name)
    origin = rested.pos(name)
    half = (box.corners()[:, :2].max(axis=0) - box.corners()[:, :2].min(axis=0)) / 2 + ASIDE_MARGIN
    offset = box.center[:2] - origin[:2]
    taken = [avoid] + [
        (world.box(o).corners()[:, :2].min(axis=0), world.box(o).corners()[:, :2].max(axis=0))
        for o in world.objects() if o != name and world.has(o)
    ]  # fmt: skip
    steps = np.arange(-0.3, 0.3 + 1e-9, ASIDE_STEP)
    spots = sorted(
        (origin[:2] + np.array([dx, dy]) for dx in steps for dy in steps),
        key=lambda p: float(np.linalg.norm(p - origin[:2])),
    )
    for spot in spots:
        center = spot + offset
        low, high = center - half, center + half
        inside = np.all(low >= world.low[:2]) and np.all(high <= world.high[:2])
        if inside and not any(np.all(low < t[1]) and np.all(t[0] < high) for t in taken):
            candidate = np.array([*spot, origin[2]])
            if usable is None or usable(candidate):
                return candidate
    return None


def free_at(world: World, name: str, point: np.ndarray, margin: float = 0.01) -> bool:
    """Whether the hand may come down at `point` (xy): no object but `name`, and no fixture, stands there."""
    for other in world.objects():
        if other == name or not world.has(other):
            continue
        box = world.box(other)
        low, high = box.corners()[:, :2].min(axis=0) - margin, box.corners()[:, :2].max(axis=0) + margin
        if np.all(point[:2] >= low) and np.all(point[:2] <= high):
            return False
    return True
