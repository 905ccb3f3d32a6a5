"""The robot and skill constants both skill stacks share, each defined once with the rule it encodes.

The careful skills (`pick_place`, `pushing`, `articulation`, for tries long enough to plan around a
cluttered scene) and the direct ones (`handling`, `carrying`, `motions`, for tight step budgets) read
these. Where the two need different values, the two names say what differs; no name is defined twice.
"""

from __future__ import annotations

from faea.contract.action import ActionSpace
from faea.contract.results import STATE_RESOLUTION

OPEN, CLOSED = -1.0, 1.0  # the gripper command: fingers apart, fingers together

# The Panda's fingers open to 8 cm: an object this wide or less, across its narrow side, fits.
GRIP_WIDTH = 0.068
FINGER_DEPTH = 0.03  # the finger pads reach this far below an object's top without the palm touching it
FINGER_REACH = 0.045  # open, each finger's middle sits this far from the grasp point along the closing axis

# --- closing the fingers ---------------------------------------------------------------------
# LIBERO's skills close for a fixed 12 control steps: its action space says closing_steps 8 (the
# Panda's fingers, open to closed), and 8 + CLOSE_MARGIN would be 10, not the 12 the skills' success
# rates were measured with; so the LIBERO side keeps this constant rather than read the action space.
CLOSE_STEPS = 12
CLOSE_MARGIN = 2  # the tabletop skills close for the action space's closing_steps and this margin ...
CLOSE_STEPS_UNSTATED = 3  # ... or, where it states none, this (the Panda closes on a 4 cm cube in one step)


def careful_close_steps(action: ActionSpace) -> int:
    """Control steps a careful skill closes (or opens) for: `CLOSE_STEPS`, or longer where the action
    space's fingers take longer (MetaWorld's Sawyer)."""
    return max(CLOSE_STEPS, close_steps(action))


def close_steps(action: ActionSpace) -> int:
    """Control steps a tabletop grasp closes for: the action space's closing_steps and `CLOSE_MARGIN`,
    else `CLOSE_STEPS_UNSTATED`."""
    steps = action.closing_steps
    return steps + CLOSE_MARGIN if steps is not None else CLOSE_STEPS_UNSTATED


# --- telling a held object (`grasping.held`) --------------------------------------------------
# The fingers closed on nothing read the action space's `gripper_closed_empty` (the Panda: 2 mm, or 0);
# a reading one state resolution above it has something between the fingers.
EMPTY_MARGIN = STATE_RESOLUTION
# A pick that lifts all the way to its carry height (10 cm and more) checks the object's top:
# one that rose this much went up with the hand.
HELD_RISE_FULL_LIFT = 0.02
SHORT_LIFT = 0.03  # a grab checks its hold after rising only this much (a tight step budget) ...
HELD_RISE_SHORT_LIFT = 0.6 * SHORT_LIFT  # ... and an object whose top rose this much with the hand is held
HELD_RAISED = 0.01  # an object raised this much off where it rested at reset, at the hand, is in it
HELD_REACH = 0.05  # ... at the hand: its box centre within its largest half-extent plus this of the hand
# Fingers that read closed on nothing may still hold a part thinner than the margin (a bowl's rim, a
# wire handle): an object whose top went this far up with the hand, at the hand, is in it all the same.
HELD_RISE_FINGERS_CLOSED = 0.05

# --- letting go ------------------------------------------------------------------------------
# The fingers open with the carried object's bottom this far above where it goes. Onto a support
# the geometry describes by a mesh's collision box or a region's box (a plate, a basket, a stove's
# cook region), whose top can lie a centimetre off the surface the object meets: 1.5 cm.
RELEASE_GAP_MESH_SUPPORT = 0.015
# Onto a support whose box is its shape (a cube, a bin's floor): 4 mm, so it does not topple.
RELEASE_GAP_BOX_SUPPORT = 0.004

# --- travelling ------------------------------------------------------------------------------
# Degrees a transit segment may end with the hand still turning toward its orientation (the
# descent after it finishes the turn).
TRANSIT_ANGLE = 10.0
# Under a tight step budget (a 50-step try) a transit waits less for the turn: 12°.
TRANSIT_ANGLE_FEW_STEPS = 12.0
