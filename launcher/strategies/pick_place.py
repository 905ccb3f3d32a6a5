"""Pick-and-place for LIBERO, from tool state alone (robosuite's tasks: `faea.launcher.strategies.robosuite`).

The strategy reads the instruction's two nouns ("pick up the ketchup and place it in the
basket"), finds them among the state's field names (``ketchup_1_pos``, ``basket_1_contain_region_pos``)
and plays a top-down grasp: above the object, down, close, lift, over the goal, down, open. Every
move is an absolute target with a tolerance, so one `step` call is one motion segment; a grasp
that slips is noticed (the object did not rise with the hand) and retried from above.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from faea.launcher.strategies import Move, TryReport

CLEARANCE = 0.2  # metres above the higher of object and goal for transit (a held bottle hangs low)
GRASP_DEPTH = 0.0  # hand height relative to the object's body origin when closing
RELEASE_HEIGHT = 0.08  # above the goal position when opening
HELD_RISE = 0.02  # the object rose this much with the hand: it is held
CLOSE_STEPS = 10  # the fingers travel open to closed in about 8 control steps
DESCEND_STEPS = 12  # per call while descending, so a stall is seen early
STALL = 0.003  # the hand went down less than this in one descending call: it is blocked

_STOP = {"the", "a", "an", "it", "of", "up", "and", "on", "in", "into", "onto", "top", "to", "both"}


def _words(text: str) -> set[str]:
    return {w for w in re.split(r"[^a-z0-9]+", text.lower()) if w and w not in _STOP and not w.isdigit()}


_VERB = r"(?:pick(?: up)?|grab|take|put|place|move)\s+(?:the\s+)?"
_PREP = r"\s+(?:in|into|on|onto|inside|to)\s+(?:the\s+)?"
_PATTERNS = (
    re.compile(_VERB + r"(.+?)\s+and\s+\w+\s+it" + _PREP + r"(.+)$"),  # "pick X and place it in Y"
    re.compile(_VERB + r"(.+?)" + _PREP + r"(.+)$"),  # "put X on Y"
)


def parse_instruction(instruction: str) -> tuple[str, str]:
    """The object and goal phrases of "pick (up) the X and place it in the Y" / "put the X on the Y"."""
    text = instruction.lower().strip().rstrip(".")
    for pattern in _PATTERNS:
        if match := pattern.match(text):
            return match[1], match[2]
    raise ValueError(f"not a pick-and-place instruction: {instruction!r}")


def best_field(phrase: str, fields: list[str], suffix: str) -> str:
    """The state field ending in `suffix` whose name shares most words with `phrase`."""
    wanted = _words(phrase)
    scored = [(len(wanted & _words(f.removesuffix(suffix))), -len(f), f) for f in fields if f.endswith(suffix)]
    score, _, name = max(scored, default=(0, 0, ""))
    if score == 0:
        raise ValueError(f"no state field matches {phrase!r}; fields: {', '.join(fields)}")
    return name


class PickPlace:
    """Top-down pick-and-place of one object onto (or into) one goal, re-planned from each state."""

    def __init__(
        self,
        task: str,
        object_field: str | None = None,
        goal_field: str | None = None,
        grasp_depth: float = GRASP_DEPTH,
        release_height: float = RELEASE_HEIGHT,
    ) -> None:
        self.task = task
        self.instruction: str | None = None
        self.object_field = object_field
        self.goal_field = goal_field
        self._fixed_fields = object_field is not None
        self.grasp_depth = grasp_depth
        self.release_height = release_height
        self.start({}, 1, None)

    def start(self, opening: dict[str, Any], attempt: int, previous: TryReport | None) -> None:
        self.instruction = opening.get("instruction", self.instruction)
        if not self._fixed_fields:
            self.object_field = self.goal_field = None
        self.phase = "above"
        self.grasp_z = 0.0
        self.safe = 0.0
        self._last_z: float | None = None

    def _fields(self, state: dict[str, Any]) -> None:
        if self.object_field is not None:
            return
        assert self.instruction is not None
        obj, goal = parse_instruction(self.instruction)
        names = list(state)
        self.object_field = best_field(obj, names, "_pos")
        regions = [n for n in names if n.endswith("_region_pos")]
        goal_name = best_field(goal, names, "_pos")
        # A goal region the task names (the basket's inside) beats the goal object's origin.
        region = next((r for r in regions if r.startswith(goal_name.removesuffix("_pos"))), None)
        self.goal_field = region or goal_name

    def next_move(self, state: dict[str, Any]) -> Move:
        self._fields(state)
        hand = np.asarray(state["hand_pos"])
        obj = np.asarray(state[self.object_field])
        goal = np.asarray(state[self.goal_field]) if self.goal_field else obj + np.array([0.0, 0.0, 0.15])
        if self.phase in ("above", "descend"):  # fixed at the grasp: a held object rises with the hand
            self.safe = max(obj[2], goal[2]) + CLEARANCE
        safe = self.safe
        held = state.get("gripper_opening", 0.0) > 0.005 and obj[2] > self.grasp_z + HELD_RISE

        lifted = self.phase == "lift" and hand[2] > self.grasp_z + 0.05
        if (lifted or self.phase in ("carry", "lower")) and not held:
            self.phase = "above"  # the object slipped or was never held: start over
        if self.phase == "above":
            if np.linalg.norm(hand[:2] - obj[:2]) > 0.01 or hand[2] < obj[2] + 0.05:
                return Move([*obj[:2].tolist(), max(hand[2], safe)], -1.0, 60, 0.01)
            self.phase = "descend"
        if self.phase == "descend":
            target = [*obj[:2].tolist(), obj[2] + self.grasp_depth]
            # A tall object stops the palm before the hand reaches its origin: grasp it there.
            stalled = self._last_z is not None and self._last_z - hand[2] < STALL and hand[2] > target[2] + 0.008
            self._last_z = float(hand[2])
            if np.linalg.norm(hand - target) > 0.006 and not stalled:
                return Move(target, -1.0, DESCEND_STEPS, 0.005)
            self.phase = "lift"
            self._last_z = None
            self.grasp_z = float(obj[2])
            grip = [*obj[:2].tolist(), min(target[2], hand[2] - 0.005)]
            return Move(grip, 1.0, CLOSE_STEPS)  # close on the object
        if self.phase == "lift":
            if hand[2] < safe - 0.01:
                return Move([*hand[:2].tolist(), safe], 1.0, 40, 0.01)
            self.phase = "carry"
        if self.phase == "carry":
            if np.linalg.norm(hand[:2] - goal[:2]) > 0.01:
                return Move([*goal[:2].tolist(), max(hand[2], safe)], 1.0, 60, 0.008)
            self.phase = "lower"
        if self.phase == "lower":
            target = [*goal[:2].tolist(), goal[2] + self.release_height]
            if np.linalg.norm(hand - target) > 0.01:
                return Move(target, 1.0, 40, 0.008)
            self.phase = "release"
            return Move(target, -1.0, CLOSE_STEPS)
        # Released: back off upward, then hold still while the benchmark's success settles.
        return Move([*hand[:2].tolist(), max(hand[2], safe)], -1.0, 20, 0.01)


def LiberoPickPlace(task: str) -> PickPlace:
    """The scripted strategy for a LIBERO pick-and-place task (reset's instruction names both things)."""
    return PickPlace(task)


def covers_libero(task: str) -> bool:
    return True  # whether the instruction parses is known only at reset
