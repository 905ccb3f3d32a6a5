"""Reflection between tries: read why the last try failed, and change what the next one does.

The scripted agent's counterpart of the paper's "reflect, try again". Each failed try leaves a
reason (the failing skill says what it saw) and the last state; `Lessons.learn` turns them into
changes for the next plan:

- a grasp that missed (the fingers closed on air, or the object did not rise): drop any
  correction to that object's grasp and start from the next grasp candidate;
- an object placed off its target: move the goal point by the error the last state shows (up
  to `MAX_SHIFT`), so the next release lands where it should;
- a joint short of its range: come at its handle with the other hand orientation.

Every lesson is also written down (`notes`), so the run's record says what was changed and why.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from faea.skills import TryReport

MAX_SHIFT = 0.05  # metres: a larger miss is not a placement error but a different failure

GRASP_MISSED = re.compile(r"could not grasp (\S+):")
JOINT_SHORT = re.compile(r"(\S+) did not (?:reach|turn into) its")


@dataclass
class Lessons:
    grasp_start: dict[str, int] = field(default_factory=dict)  # object -> first grasp candidate
    grasp_offset: dict[str, np.ndarray] = field(default_factory=dict)  # object -> grasp point correction
    place_shift: dict[str, np.ndarray] = field(default_factory=dict)  # object -> goal point correction
    joint_approach: dict[str, int] = field(default_factory=dict)  # joint -> approaches already made
    notes: list[str] = field(default_factory=list)

    def learn(
        self,
        previous: TryReport,
        attempts_per_grasp: int,
        placements: Callable[[dict[str, Any]], list[tuple[str, np.ndarray, np.ndarray]]],
    ) -> None:
        """Take the lessons of a failed try. `placements(state)` lists, for that state, each object
        that had to be placed: (name, where it is, where it should be)."""
        reason = previous.reason
        missed = GRASP_MISSED.search(reason)
        if missed:
            name = missed[1]
            self.grasp_offset.pop(name, None)
            self.grasp_start[name] = self.grasp_start.get(name, 0) + attempts_per_grasp
            self.notes.append(f"try {previous.attempt}: the grasp of {name} missed; next: another grasp candidate")
            return
        short = JOINT_SHORT.search(reason)
        if short:
            name = short[1]
            self.joint_approach[name] = self.joint_approach.get(name, 0) + 1
            self.notes.append(f"try {previous.attempt}: {name} fell short; next: the other hand orientation")
            return
        for name, now, goal in placements(previous.last_state):
            error = goal[:2] - now[:2]
            if 0.005 < float(np.linalg.norm(error)) <= MAX_SHIFT:
                self.place_shift[name] = self.place_shift.get(name, np.zeros(2)) + error
                self.notes.append(
                    f"try {previous.attempt}: {name} ended {np.linalg.norm(error) * 100:.1f} cm off its goal; "
                    "next: aim that much the other way"
                )
