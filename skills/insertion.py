"""Insertion with orientation alignment, and pushing with a held tool: closed loops on measured poses.

An insertion brings a held object's leading point to the origin of a target frame whose x axis is
the way in (a hole's frame, `<x>_hole_pos`/`_rpy`; or the pose the object must take, `goal_pos`/
`goal_rpy`), with the object's axes on the frame's. The hand pose that does it follows from the
grasp as measured (hand relative to object, both from the state). Open-loop targets miss a 3 mm
(0.5 mm) clearance by the PD controller's few millimetres of lag under load, so the last
centimetres are a loop: measure the leading point in the frame, take the lateral error off the
command, advance along x only while the lateral error is inside the gate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from faea.contract.results import STATE_RESOLUTION
from faea.contract.rotations import Pose, rpy, rpy_to_matrix
from faea.contract.skills import FailureReason
from faea.skills import Chain, chain, move
from faea.skills.carrying import Carry, YawFit
from faea.skills.constants import CLOSED
from faea.skills.failure import Failure
from faea.skills.handling import Grab, flat, paced
from faea.skills.lessons import Lessons
from faea.skills.phases import InsertPhase, Step, ToolPushPhase, idle
from faea.skills.pick_place import Pick
from faea.skills.world import World, reach_along, wrap, yaw_of

Frame = Callable[[World], Pose]  # a target frame, as the state has it now
STANDOFF = 0.02  # the leading point waits this far in front of the entry face before going in
ADVANCE = 0.02  # ... and goes in this far per aligned call (2 control steps)
GAIN = 0.6  # of the measured lateral error taken off the command per step
RESOLUTION = STATE_RESOLUTION  # the state's positions are known to this
PRESS = 0.002  # a probe presses the lead point this far past the face (more lets the grip slip)
DITHER = 10  # readings averaged when the clearance is finer than that (the first two are dropped)
# Lateral offsets (frame y, z; metres) tried at the face, spread over the goal's own 1 mm rounding.
SEARCH = (
    [(0.0, 0.0)]
    + [(s * k * 3e-4, 0.0) for k in (1, 2, 3) for s in (1, -1)]
    + [(y, z) for z in (3e-4, -3e-4) for y in (0.0, 3e-4, -3e-4, 6e-4, -6e-4)]
)
PUSH_PACE = 0.02  # a tool push moves about this far per control step (0.4 m/s): the object stops with it


def state_frame(prefix: str) -> Frame:
    """The frame of `<prefix>_pos` and `<prefix>_rpy` in the state."""
    return lambda w: Pose.at(w.state[f"{prefix}_pos"], w.state[f"{prefix}_rpy"])


def pose(world: World, name: str) -> Pose:
    return Pose(world.pos(name), world.rotation(name))


def hand_pose(world: World) -> Pose:
    return Pose.at(world.hand, world.state.get("hand_rpy", [180.0, 0.0, world.hand_yaw()]))


@dataclass
class Insert:
    """Bring the held object's `lead` point (object frame) to `frame`'s origin, its axes on the frame's.

    `entry` is the frame-x of the receptacle's face (the lead point waits `STANDOFF` in front of it);
    `depth` the frame-x to push the lead point to; `gate` the lateral error allowed while advancing.
    """

    name: str
    frame: Frame
    lead: np.ndarray
    entry: float
    depth: float
    gate: float
    lessons: Lessons = field(default_factory=Lessons)
    steps: int = 2
    failed: Failure | None = None
    phase: InsertPhase = InsertPhase.LIFT
    command: np.ndarray | None = None
    loops: int = 0
    best: float = -1.0
    orientation: list[float] | None = None
    samples: list[np.ndarray] = field(default_factory=list)
    probe: np.ndarray | None = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    offsets: list[tuple[float, float]] = field(default_factory=lambda: list(SEARCH))
    tried_at: tuple[float, float] | None = None

    def lead_in_frame(self, world: World) -> np.ndarray:
        return (self.frame(world).inverse() @ pose(world, self.name)).point(self.lead)

    def hand_goal(self, world: World, lead_x: float) -> Pose:
        """The hand pose that puts the lead point at frame-x `lead_x` on the axis, axes aligned."""
        grip = pose(world, self.name).inverse() @ hand_pose(world)  # the hand in the object, as held
        placed = self.frame(world) @ Pose(np.array([lead_x, 0.0, 0.0]) - self.lead, np.eye(3))  # the object there
        return placed @ grip

    def next_move(self, world: World) -> Chain | None:
        steps: dict[InsertPhase, Step] = {
            InsertPhase.LIFT: self._lift,
            InsertPhase.PRE: self._pre,
            InsertPhase.LOOP: self._loop,
            InsertPhase.DITHER: self.dither,
            InsertPhase.PROBE: self.search,
            InsertPhase.IN: idle,
        }
        return steps[self.phase](world)

    def _lift(self, world: World) -> Chain:
        """Clear of the table and of the receptacle's height before turning."""
        self.phase = InsertPhase.PRE
        origin = self.frame(world).position
        z = max(float(world.hand[2]) + 0.05, float(origin[2]) + (float(world.hand[2]) - float(world.pos(self.name)[2])))
        return [move(world.clip(np.array([*world.hand[:2], z])), CLOSED, 20, 0.015)]

    def _pre(self, world: World) -> Chain:
        """The lead point `STANDOFF` in front of the entry face, the object's axes on the frame's."""
        self.phase = InsertPhase.LOOP if self.gate >= RESOLUTION else InsertPhase.DITHER
        goal = self.hand_goal(world, self.entry - STANDOFF * (2.0 - self.lessons.slow))
        self.command = target = goal.position
        self.orientation = orientation = rpy(goal.rotation)
        return chain([move(world.clip(target), CLOSED, 40, 0.004, orientation, angle_tolerance=1.0),
                      move(world.clip(target), CLOSED, 3, None, orientation)])  # fmt: skip

    def _loop(self, world: World) -> Chain:
        """Take the measured lateral error off the command; advance along the axis while aligned."""
        assert self.command is not None
        self.loops += 1
        error = self.lead_in_frame(world)
        self.best = max(self.best, float(error[0]))
        axes = self.frame(world).rotation
        lateral = axes @ np.array([0.0, error[1], error[2]])
        aligned = float(np.hypot(error[1], error[2])) <= self.gate
        self.command = self.command - GAIN * lateral
        if aligned:  # in along the axis, a step at a time, never past the depth; once in, all the way
            inside = float(error[0]) > self.entry + 0.01
            step = self.depth - float(error[0]) if inside else ADVANCE * self.lessons.slow
            goal_x = min(max(float(error[0]), self.entry - STANDOFF) + step, self.depth)
            self.command = self.command + axes[:, 0] * (goal_x - float(error[0]))
        # Re-aim the hand so that the object (as it sits in the fingers now) lines up with the frame.
        rotation = self.hand_goal(world, float(error[0])).rotation
        return chain([move(world.clip(self.command), CLOSED, self.steps, None, rpy(rotation)),
                      move(world.clip(self.command), CLOSED, 1, None, rpy(rotation))])  # fmt: skip

    def lead_world(self, world: World) -> np.ndarray:
        return pose(world, self.name).point(self.lead)

    def dither(self, world: World) -> Chain | None:
        """Finer than the state's 1 mm: hold the hand at targets spread over a millimetre and average
        where the lead point reads against where the hand was sent (the rounding averages out): the
        lead point is then known to about 0.1 mm relative to the command."""
        assert self.command is not None
        if self.probe is not None:
            self.samples.append(self.lead_world(world) - self.probe)
        if len(self.samples) < DITHER:
            k = len(self.samples) + 1
            spread = np.array([(k * 0.6180339) % 1.0, (k * 0.4142136) % 1.0, (k * 0.7320508) % 1.0]) - 0.5
            self.probe = self.command + spread * RESOLUTION
            return [move(world.clip(self.probe), CLOSED, 2, None, self.orientation)]
        self.offset = np.mean(self.samples[2:], axis=0)  # the lead point minus the command
        self.phase = InsertPhase.PROBE
        return self.search(world)

    def command_for(self, world: World, x: float, y: float = 0.0, z: float = 0.0) -> np.ndarray:
        """The hand command that puts the lead point at (x, y, z) in the frame."""
        return self.frame(world).point([x, y, z]) - self.offset

    def search(self, world: World) -> Chain | None:
        """The goal itself is known only to the state's 1 mm: press the lead point against the face at
        lateral offsets spread over that millimetre until it goes in (it then reads past the face)."""
        if self.tried_at is not None and float(self.lead_in_frame(world)[0]) > self.entry + PRESS / 2:
            self.phase = InsertPhase.IN  # in the hole: push home from where it went in
            y, z = self.tried_at
            end = self.command_for(world, self.depth, y, z)
            return chain([*paced(world, self.command_for(world, self.entry + 0.002, y, z), end, 0.003, CLOSED,
                                 self.orientation), move(world.clip(end), CLOSED, 5, None, self.orientation)])  # fmt: skip
        if not self.offsets:
            self.phase = InsertPhase.IN
            detail = f"{self.name} did not go in at any of the lateral offsets tried"
            self.failed = Failure(FailureReason.BLOCKED, detail, self.name)
            return None
        y, z = self.tried_at = self.offsets.pop(0)
        back = self.command_for(world, self.entry - 0.002, y, z)
        press = self.command_for(world, self.entry + PRESS, y, z)
        return chain([move(world.clip(back), CLOSED, 2, None, self.orientation),
                      move(world.clip(press), CLOSED, 6, None, self.orientation)])  # fmt: skip

    def reflect(self, world: World, lessons: Lessons) -> None:
        """Stuck at the face or too slow: come in slower and more carefully next time."""
        lessons.slow = max(0.5, lessons.slow * 0.75)
        lessons.notes.append(f"insert: got to frame-x {self.best:+.3f} m; next try slower ({lessons.slow:.2f})")


@dataclass
class ToolPush:
    """Push an object to a goal with the tip of a held tool: turn the tool along the push line, set its
    tip behind the object at the object's mid-height, push through, and hold still."""

    tool: str
    name: str
    goal: Callable[[World], np.ndarray]
    lessons: Lessons = field(default_factory=Lessons)
    failed: Failure | None = None
    phase: ToolPushPhase = ToolPushPhase.PUSH

    def tip(self, world: World) -> np.ndarray:
        """The tool's end nearer the object (along its long axis)."""
        box = world.box(self.tool)
        long_dir, long_half, _, _ = box.horizontal_extents()
        if float(np.dot(long_dir, world.pos(self.name) - box.center)) < 0:
            long_dir = -long_dir
        return box.center + long_dir * long_half

    def next_move(self, world: World) -> Chain | None:
        steps: dict[ToolPushPhase, Step] = {ToolPushPhase.PUSH: self._push, ToolPushPhase.DONE: idle}
        return steps[self.phase](world)

    def _push(self, world: World) -> Chain:
        target = world.box(self.name)
        goal = self.goal(world)
        direction = flat(goal - target.center)
        tool = world.box(self.tool)
        tip = self.tip(world)
        turn = wrap(yaw_of(direction) - yaw_of(flat(tip - tool.center)))
        yaw = wrap(world.hand_yaw() + turn)
        # The tip relative to the hand, once the hand has turned by `turn` about the vertical.
        spin = rpy_to_matrix([0.0, 0.0, turn])
        tip_from_hand = spin @ (tip - world.hand)
        low = table_height(world) + 0.004 + (float(world.hand[2]) - tool.bottom)  # the tool's bottom just off the table
        reach = reach_along(world, self.name, direction)
        start_tip = np.array([*(target.center[:2] - direction[:2] * (reach + 0.01)), 0.0])
        # The tip stops where the object's centre is 1 cm short of the goal (it slides on a little).
        end_tip = np.array([*(goal[:2] - direction[:2] * (reach + 0.01 - self.lessons.reach)), 0.0])
        orientation = world.down(yaw)
        start = start_tip - tip_from_hand
        end = end_tip - tip_from_hand
        start[2] = end[2] = max(low, world.support_height())
        self.phase = ToolPushPhase.DONE
        over = np.array([*start[:2], max(float(world.hand[2]), start[2] + 0.02)])
        return chain([
            move(world.clip(over), CLOSED, 30, 0.012, orientation, angle_tolerance=3.0),
            move(world.clip(start), CLOSED, 15, 0.006, orientation),
            *paced(world, start, end, PUSH_PACE, CLOSED, orientation),
            move(world.clip(end), CLOSED, 4, None, orientation),
            move(world.clip(end), CLOSED, 4, None, orientation),
        ])  # fmt: skip

    def reflect(self, world: World, lessons: Lessons) -> None:
        """Pushed past the goal or short of it: next time stop the tip that much earlier (later)."""
        goal = self.goal(world)
        box = world.box(self.name)
        direction = flat(
            goal - np.asarray(world.opening.state[f"{self.name}_pos"], dtype=float) * np.array([1.0, 1.0, 0.0])
        )
        past = float(np.dot((box.center - goal)[:2], direction[:2]))
        lessons.reach -= float(np.clip(past, -0.05, 0.05))
        lessons.notes.append(f"tool push: the object ended {past:+.3f} m past the goal; reach {lessons.reach:+.3f} m")


def table_height(world: World) -> float:
    """The table top: the lowest bottom of the objects at reset (they all rest on it then)."""
    at_reset = world.at_reset()
    bottoms = [at_reset.box(name).bottom for name in at_reset.objects() if f"{name}_pos" in at_reset.state]
    return min(bottoms) if bottoms else world.support_height()


def insertion(world: World, name: str, target: str, lessons: Lessons) -> Insert | None:
    """The insertion of held `name` into `target`, where the target is a frame the state gives
    (``<target>_pos``/``_rpy``): a hole through its receptacle's box along x (a region with a radius,
    of its receptacle), or a pose the object must take (its leading face against the receptacle's).
    None where the target is no frame."""
    region = world.regions().get(target)
    if region is None or f"{target}_rpy" not in world.state or f"{target}_pos" not in world.state:
        return None
    entry_geometry = world.objects()[name]
    size, center = np.asarray(entry_geometry.size, dtype=float), np.asarray(entry_geometry.center, dtype=float)
    frame = state_frame(target)
    receptacle = region.of
    if region.radius is not None and receptacle in world.objects() and region.radius > float(size[1]):
        lead = center + np.array([size[0], 0.0, 0.0])  # the head: the +x end
        entry = -float(world.objects()[receptacle].size[0])  # the hole runs through its box along x
        clearance = float(region.radius) - float(size[1])
        depth = 0.005
    else:
        lead = np.zeros(3)  # the origin goes to the frame's origin
        ahead = float(center[0] + size[0])  # how far the object reaches ahead of its origin (its pins)
        entry = receptacle_face(world, [receptacle] if receptacle else [], frame) - ahead
        clearance = STATE_RESOLUTION  # not in the state: as closely as the state tells
        depth = 0.0
    gate = max(0.6 * clearance, 0.0008)
    return Insert(name, frame, lead, entry, depth, gate, lessons=lessons)


def insertion_grasp(world: World, name: str, target: str, lessons: Lessons, careful: bool = False) -> Grab | Pick:
    """The grasp an insertion needs: for a hole or a pose, mid tail half, the head kept ahead and the
    hand's yaw in range once turned onto the frame; for a post, the ring by its handle (`careful`: the
    careful pick, lifting clear, for a try long enough; else the direct grab)."""
    if is_post(world, target):
        half = world.box(name).horizontal_extents()[1]
        handle_side = lambda w: 2 * w.box(name).center - w.pos(name)  # noqa: E731 - beyond the box centre
        if careful:
            return Pick(name, along=half - HANDLE_PAD, toward=handle_side)
        return Grab(name, along=half - HANDLE_PAD, toward=handle_side, lessons=lessons)
    size = world.objects()[name].size
    toward = lambda w: w.pos(name) + w.rotation(name)[:, 0]  # noqa: E731 - the head, to keep the grip behind it
    final_yaw = None
    if f"{target}_rpy" in world.state:
        way_in = rpy_to_matrix(world.state[f"{target}_rpy"])[:, 0]
        final_yaw = float(np.degrees(np.arctan2(way_in[1], way_in[0])))
    if careful:
        return Pick(name, along=-float(size[0]) / 2, toward=toward, final_yaw=final_yaw)
    return Grab(name, along=-float(size[0]) / 2, toward=toward, lessons=lessons, final_yaw=final_yaw)


HANDLE_PAD = 0.025  # a ring's handle is gripped this far inside its end (a finger pad's width)


def is_post(world: World, target: str) -> bool:
    """Whether a target is a post to fit a ring around: a fixture (an object with a fixed pose), or a
    goal point with no frame of its own."""
    entry = world.objects().get(target)
    if entry is not None:
        return entry.pos is not None
    region = world.regions().get(target)
    return region is not None and f"{target}_rpy" not in world.state


def ring_fit(world: World, ring: str, post: str) -> Carry:
    """The ring over its post and down onto the table around it. The post's height is not in the state:
    the ring crosses at the top of the workspace and is lowered, in guided pieces re-aimed from where
    it hangs, to the height it rested at, which only a ring around the post reaches."""
    rest_z = float(world.at_reset().pos(ring)[2])
    where = lambda w: np.array([*w.pos(post)[:2], rest_z + 0.005])  # noqa: E731
    top = float(world.high[2]) - 0.01
    return Carry(ring, where, approach=0.05, tolerance=0.01, release=True, retreat=0.1, transit=top,
                 far_side=True, guided=True, fits=square_fit(ring, post))  # fmt: skip


def square_fit(ring: str, post: str) -> YawFit:
    """The turns that square a ring with a post whose footprint is square (a square hole passes a square
    post only at its yaw modulo 90°); None for any other post, which any yaw fits."""

    def fits(world: World) -> list[float] | None:
        entry = world.objects().get(post)
        if entry is None or abs(float(entry.size[0]) - float(entry.size[1])) > 0.001:
            return None
        off = yaw_of(world.rotation(post)[:, 0]) - yaw_of(world.rotation(ring)[:, 0])
        return [wrap(off + quarter) for quarter in (0.0, 90.0, 180.0, 270.0)]

    return fits


def receptacle_face(world: World, names: list[str], frame: Any) -> float:
    """The frame-x of the receptacle's face toward the incoming object (its nearest corner)."""
    seen_from = frame(world).inverse()
    faces = []
    for name in names:
        faces.append(min(float(seen_from.point(corner)[0]) for corner in world.box(name).corners()))
    return min(faces, key=abs) if faces else 0.0
