"""MetaWorld's 50 goals in faea's goal vocabulary (`faea.contract.goals`), from each task's own success check.

MetaWorld v3 judges almost every task by one distance: the point its observation reports as the
object (the state's ``object_pos``: a puck, a handle, a button, a dial's knob) within a radius of the
goal (``goal_pos``). Those goals are ``At(object, goal)``, with the radius on the goal region; an
object fixed to a joint (a handle, a button) is not graspable, so the skill table pushes it there.
The rest say what their check says: the hand at the goal (reach), the nut higher than the goal
(disassemble), the nail driven in (hammer), the stick held while the box it moves is at the goal.
Radii and conditions: MetaWorld 3.1.1's ``evaluate_state`` of each environment.
"""

from __future__ import annotations

from typing import Any

from faea.contract.goals import Predicate

# task -> (predicates as (name, arguments...), the goal's radius (m) or half-extents, whether the object is loose)
Statement = tuple[tuple[tuple[str, ...], ...], float | tuple[float, float, float] | None, bool]

_AT = (("At", "object", "goal"),)
_HELD_AT = (("Holding", "object"), ("At", "object2", "goal"))

GOALS: dict[str, Statement] = {
    "assembly-v3": ((("Inserted", "object", "goal"),), None, True),  # the nut around the peg, hooked on it
    "basketball-v3": (_AT, 0.08, True),
    "bin-picking-v3": (_AT, 0.05, True),
    "box-close-v3": (_AT, 0.08, True),
    "button-press-topdown-v3": (_AT, 0.024, False),
    "button-press-topdown-wall-v3": (_AT, 0.024, False),
    "button-press-v3": (_AT, 0.02, False),
    "button-press-wall-v3": (_AT, 0.03, False),
    "coffee-button-v3": (_AT, 0.02, False),
    "coffee-pull-v3": (_AT, 0.07, True),
    "coffee-push-v3": (_AT, 0.07, True),
    "dial-turn-v3": (_AT, 0.07, False),
    "disassemble-v3": ((("Above", "object", "goal"),), None, True),  # the nut's centre higher than the goal
    "door-close-v3": (_AT, 0.08, False),
    "door-lock-v3": (_AT, 0.02, False),
    "door-open-v3": (_AT, (0.08, 1.0, 1.0), False),  # the handle within 8 cm of the goal along x only
    "door-unlock-v3": (_AT, 0.02, False),
    "drawer-close-v3": (_AT, 0.055, False),
    "drawer-open-v3": (_AT, 0.03, False),
    "faucet-close-v3": (_AT, 0.07, False),
    "faucet-open-v3": (_AT, 0.07, False),
    "hammer-v3": ((("Press", "object2"),), None, True),  # the nail (object2) driven 9 cm in
    "hand-insert-v3": (_AT, 0.05, True),
    "handle-press-side-v3": (_AT, 0.02, False),
    "handle-press-v3": (_AT, 0.02, False),
    "handle-pull-side-v3": (_AT, 0.08, False),
    "handle-pull-v3": (_AT, 0.02, False),
    "lever-pull-v3": (_AT, 0.025, False),  # MetaWorld checks the lever's angle, within 7.5° of the goal's
    "peg-insert-side-v3": ((("Inserted", "object", "goal"),), 0.07, True),
    "peg-unplug-side-v3": (_AT, 0.07, True),
    "pick-out-of-hole-v3": (_AT, 0.07, True),
    "pick-place-v3": (_AT, 0.07, True),
    "pick-place-wall-v3": (_AT, 0.07, True),
    "plate-slide-back-side-v3": (_AT, 0.07, False),
    "plate-slide-back-v3": (_AT, 0.07, False),
    "plate-slide-side-v3": (_AT, 0.07, False),
    "plate-slide-v3": (_AT, 0.07, False),
    "push-back-v3": (_AT, 0.07, True),
    "push-v3": (_AT, 0.05, True),
    "push-wall-v3": (_AT, 0.07, True),
    "reach-v3": ((("HandAt", "goal"),), 0.05, True),
    "reach-wall-v3": ((("HandAt", "goal"),), 0.05, True),
    "shelf-place-v3": (_AT, 0.07, True),
    "soccer-v3": (_AT, 0.07, True),
    # The box's handle (object2) within 12 cm of the goal, the stick inserted in it (stick-pull) or held (push).
    "stick-pull-v3": (
        (("Holding", "object"), ("Inserted", "object", "object2"), ("At", "object2", "goal")),
        0.12,
        True,
    ),
    "stick-push-v3": (_HELD_AT, 0.12, True),
    "sweep-into-v3": (_AT, 0.05, True),
    "sweep-v3": (_AT, 0.05, True),
    "window-close-v3": (_AT, 0.05, False),
    "window-open-v3": (_AT, 0.05, False),
}


def goal_region(task: str) -> dict[str, Any]:
    """The goal point as a region: its radius, or its half-extents where the check is along one axis."""
    _, size, _ = GOALS[task]
    if size is None:
        return {}
    return {"size": list(size)} if isinstance(size, tuple) else {"radius": size}


def stated_goal(task: str) -> dict[str, Any]:
    """``{"predicates": [...]}`` for the task, each checked against the vocabulary."""
    predicates, _, _ = GOALS[task]
    return {"predicates": [Predicate.of(*p).model_dump(mode="json", exclude_none=True) for p in predicates]}


def loose(task: str) -> bool:
    """Whether the task's object is loose (graspable); a handle, button or knob is fixed to a joint."""
    return GOALS[task][2]
