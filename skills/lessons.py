"""Reflection between tries: what failed tries taught, and the changes it makes to the next plan.

The scripted agent's counterpart of the paper's "reflect, try again". One `Lessons` serves every
skill and both tiers (the skill tier keeps one per session; the scripted agent one per run); each
skill reads the fields it uses when it is built.

The goal plan (`faea.skills.goals`, and the skill tier after a failed call) learns from the typed failure
(`Failure.reason`, and the object or joint it names, `Failure.subject`) and from the last state:

- a grasp that missed (the fingers closed on air, or the object did not rise): drop any
  correction to that object's grasp and start from the next grasp candidate;
- a joint short of its range: come at its handle with the other hand orientation;
- otherwise, an object placed off its target: move the goal point by the error the last state
  shows (up to `MAX_SHIFT`), so the next release lands where it should.

The tabletop skills (`handling`, `carrying`, `motions`, `insertion`, `robosuite`) reflect
themselves (`Reflects`): the skill running when the try ended reads the last state and changes its
own fields; a skill without a reflection of its own makes the next try more careful (`careful`).

Every lesson is also written down (`notes`), so the run's record says what was changed and why.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from faea.contract.skills import FailureReason
from faea.skills import TryReport
from faea.skills.failure import Failure

if TYPE_CHECKING:
    from faea.skills.world import World

MAX_SHIFT = 0.05  # metres: a larger miss is not a placement error but a different failure
MIN_SHIFT = 0.005  # ... and a smaller one is within the place's own accuracy
SLOWEST_CARE = 0.5  # `slow` never drops below this ...
CARE_STEP = 0.8  # ... and each try without a reflection of its own multiplies it by this

Placements = Callable[[dict[str, Any]], list[tuple[str, np.ndarray, np.ndarray]]]


@dataclass
class Lessons:
    """What failed tries taught."""

    # The LIBERO plan's (`learn`): per object or joint.
    grasp_start: dict[str, int] = field(default_factory=dict)  # object -> first grasp candidate
    grasp_offset: dict[str, np.ndarray] = field(default_factory=dict)  # object -> grasp point correction
    place_shift: dict[str, np.ndarray] = field(default_factory=dict)  # object -> goal point correction
    joint_approach: dict[str, int] = field(default_factory=dict)  # joint -> approaches already made
    push_instead: set[str] = field(default_factory=set)  # objects the hand could not take: pushed next time
    grip_instead: set[str] = field(default_factory=set)  # objects on a joint moved the other way next time
    # The tabletop skills' (`Reflects`): for the task's one plan.
    grasp_dz: float = 0.0  # grasp this much higher (+) or lower (-) than the rule says
    grasp_along: float = 0.0  # ... and this much further along the object's long axis
    aim_deg: float = 0.0  # turn a push or a strike by this much about the vertical
    reach: float = 0.0  # push or strike this much further
    release_dz: float = 0.0  # let go this much higher (+) or lower (-)
    tilt_deg: float = 0.0  # tilt the hand this much more when standing a peg up
    press: float = 0.0  # press this much further into a lever
    slow: float = 1.0  # approach tolerances and steps are scaled by this (< 1: more careful)
    notes: list[str] = field(default_factory=list)

    def after_failure(self, failure: Failure, attempts_per_grasp: int, when: str = "") -> bool:
        """What a skill's typed failure teaches the next call of that skill (the skill tier's next call
        in a session, the next try's plan): True when it taught something."""
        name = failure.subject
        if failure.reason is FailureReason.GRASP_MISSED and name:
            self.grasp_offset.pop(name, None)
            self.grasp_start[name] = self.grasp_start.get(name, 0) + attempts_per_grasp
            self.notes.append(f"{when}the grasp of {name} missed; next: another grasp candidate")
            return True
        if failure.reason is FailureReason.JOINT_SHORT and name:
            self.joint_approach[name] = self.joint_approach.get(name, 0) + 1
            self.notes.append(f"{when}{name} fell short; next: the other hand orientation")
            return True
        return False

    def learn(self, previous: TryReport, attempts_per_grasp: int, placements: Placements) -> bool:
        """Take the lessons of a failed try from its typed failure. `placements(state)` lists, for
        that state, each object that had to be placed: (name, where it is, where it should be).
        True when it taught something."""
        failure = previous.failure
        if failure is not None and self.after_failure(failure, attempts_per_grasp, f"try {previous.attempt}: "):
            return True
        taught = False
        for name, now, goal in placements(previous.last_state):
            error = goal[:2] - now[:2]
            if MIN_SHIFT < float(np.linalg.norm(error)) <= MAX_SHIFT:
                self.place_shift[name] = self.place_shift.get(name, np.zeros(2)) + error
                self.notes.append(
                    f"try {previous.attempt}: {name} ended {np.linalg.norm(error) * 100:.1f} cm off its goal; "
                    "next: aim that much the other way"
                )
                taught = True
        return taught

    def careful(self, previous: TryReport, skill: str) -> None:
        """A try that ended in a skill with no reflection of its own: the next one more carefully."""
        self.slow = max(SLOWEST_CARE, self.slow * CARE_STEP)
        self.notes.append(f"{skill}: {previous.reason}; next try more carefully")


@runtime_checkable
class Reflects(Protocol):
    """A skill that reads the last state of a failed try and leaves its lesson (the tabletop skills)."""

    def reflect(self, world: World, lessons: Lessons) -> None: ...
