"""The phases of each skill's phase machine, typed: one `Enum` per skill, with what each phase does.

A skill keeps its phase in `phase` and dispatches on it through an explicit table (a dict from the
phase to the bound method that makes that phase's next `step` call, a `Step`); a phase that has
nothing more to do maps to `idle`.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from faea.skills import Chain
    from faea.skills.world import World

Step = Callable[["World"], "Chain | None"]


def idle(world: World) -> None:
    """A finished skill's step: nothing more to do."""
    return None


class PickPhase(Enum):  # `pick_place.Pick`
    PLAN = "plan"  # plan a grasp and approach it
    APPROACH = "approach"  # over the grasp point: close there
    CLOSED = "closed"  # closed above the grasp point: lift in a call of its own
    LIFT = "lift"  # lifted: check that the object came up
    DONE = "done"


class PlacePhase(Enum):  # `pick_place.Place`
    CARRY = "carry"  # carry the held object over its goal (and down onto it)
    CORRECT = "correct"  # over the goal: measure the object, correct the hand, go down
    RELEASE = "release"  # let go and back off up
    DONE = "done"


class TurnPhase(Enum):  # `articulation.Turn`
    GRIP = "grip"  # grip the knob across its bar
    TURN = "turn"  # turn it a piece at a time (or let go and grip again)
    DONE = "done"


class JointPhase(Enum):  # `articulation.MoveJoint`
    APPROACH = "approach"  # take hold of the handle, or set the fingers behind it
    MOVE = "move"  # pull or push it along its path a piece at a time
    DONE = "done"


class GrabPhase(Enum):  # `handling.Grab`
    PLAN = "plan"  # come down onto the grasp, close and rise, in one call
    CHECK = "check"  # risen: check the hold (or grasp again, lower)
    DONE = "done"


class CarryPhase(Enum):  # `carrying.Carry`
    CARRY = "carry"  # to the goal, or over it first
    LOWER = "lower"  # down onto the goal (in guided pieces, or in one move)
    RELEASE = "release"  # let go and back off up
    DONE = "done"


class StrikePhase(Enum):  # `motions.Strike`
    STRIKE = "strike"  # drive through the ball
    WATCH = "watch"  # watch it roll


class StandPhase(Enum):  # `motions.StandUp`
    GRAB = "grab"  # grip the bar loosely by one end
    TILT = "tilt"  # lift it clear and tilt the hand
    SWING = "swing"  # wait for it to hang vertical, then set it down
    DONE = "done"


class InsertPhase(Enum):  # `insertion.Insert`
    LIFT = "lift"  # up, clear of the table and the receptacle
    PRE = "pre"  # the lead point in front of the entry face, axes aligned
    LOOP = "loop"  # closed loop on the measured lead point, in along the axis
    DITHER = "dither"  # finer than the state's resolution: average readings over spread targets
    PROBE = "probe"  # press against the face at lateral offsets until it goes in
    IN = "in"  # pushed home (or given up)


class ToolPushPhase(Enum):  # `insertion.ToolPush`
    PUSH = "push"  # set the tool's tip behind the object and push through
    DONE = "done"


class DoorPhase(Enum):  # `robosuite.OpenDoor`
    PROBE = "probe"  # press the lever down a little
    MEASURE = "measure"  # read the lever's radius and direction from how the handle moved
    TURN = "turn"  # walk the hand round the lever's arc past the latch
    PULL = "pull"  # drag the door open
