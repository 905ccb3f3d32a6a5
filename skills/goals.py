"""The scripted agent's plan over the five primitives: the goal's skill calls, played as step calls.

The same plan the task-agnostic goal client plays over the skill tier (`faea.skills.plan`), and the
same skills (`faea.skills.library`): each call's skill is built from the world as it is when the call
starts and answers one step call at a time; a skill that lets an object go is followed by holds while
anything moves; a call that fails ends the try. Between tries the plan reflects on how the try ended
(`Lessons`): the typed failure, where placed objects ended, and the skill that was running.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.contract import ResetResult
from faea.contract.skills import FailureReason
from faea.skills import Chain, TryReport, move
from faea.skills.constants import OPEN
from faea.skills.failure import Failure
from faea.skills.lessons import Lessons, Reflects
from faea.skills.library import GRASPS_PER_PICK, Sequence, Skill, build
from faea.skills.plan import LET_GO, PlannedCall, plan
from faea.skills.runner import MAX_STEP_CALLS, SETTLE_HOLDS, SETTLE_STEPS
from faea.skills.targets import place_target
from faea.skills.world import World


class GoalStrategy:
    """Plays the goal's skill calls as step calls, re-planned at every try with what earlier tries taught."""

    def __init__(self, task: str, lessons: Lessons | None = None) -> None:
        self.task = task
        self.lessons = lessons or Lessons()
        self.world: World | None = None
        self.calls: list[PlannedCall] = []
        self.index = 0
        self.skill: Skill | None = None
        self.last: Skill | None = None
        self.failed: Failure | None = None
        self.step_calls = 0
        self.holds = 0

    def start(self, opening: ResetResult, attempt: int, previous: TryReport | None) -> None:
        if previous is not None and not previous.success and self.world is not None:
            self._reflect(previous)
        self.world = World(opening)
        self.calls = plan(self.world, self.lessons)
        self.index, self.skill, self.last, self.failed, self.step_calls, self.holds = 0, None, None, None, 0, 0

    @property
    def failure(self) -> Failure | None:
        return self.failed

    @property
    def notes(self) -> list[str]:
        return self.lessons.notes

    def next_move(self, state: dict[str, Any]) -> Chain | None:
        assert self.world is not None
        world = self.world
        world.update(state)
        while self.failed is None:
            if self.holds > 0 and world.state.get("moving"):  # let what was let go come to rest
                self.holds -= 1
                return [move(world.clip(world.hand), OPEN, SETTLE_STEPS)]
            self.holds = 0
            if self.skill is None and not self._next_skill(world):
                return None
            assert self.skill is not None
            segments = self.skill.next_move(world)
            if segments is not None:
                self.step_calls += 1
                if self.step_calls <= MAX_STEP_CALLS:
                    return segments
                self.failed = Failure(
                    FailureReason.BLOCKED, f"the skill made {MAX_STEP_CALLS} step calls without finishing"
                )
                return None
            if self.skill.failed is not None:
                self.failed = self.skill.failed
                return None
            self.holds = SETTLE_HOLDS if self.calls[self.index].call.tool in LET_GO else 0
            self.last, self.skill, self.index, self.step_calls = self.skill, None, self.index + 1, 0
        return None

    def _next_skill(self, world: World) -> bool:
        """Build the next call's skill from the world now; False when the plan is done or it cannot be built."""
        if self.index >= len(self.calls):
            return False
        call = self.calls[self.index].call
        built = build(world, call.tool, call.arguments, self.lessons)
        if isinstance(built, Failure):
            self.failed = built
            return False
        self.skill = built
        return True

    def _placements(self, state: dict[str, Any]) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """Each object the plan places on a region or an object: where it is in `state`, where it should be."""
        assert self.world is not None
        last = World(self.world.opening)
        last.update(state)
        found = []
        for planned in self.calls:
            call = planned.call
            target = call.arguments.get("target")
            name = str(call.arguments.get("object", ""))
            if call.tool == "place" and isinstance(target, str) and last.has(name) and last.has(target):
                found.append(
                    (name, last.pos(name), place_target(last, str(call.arguments["relation"]), target, name)[0])
                )
        return found

    def _reflect(self, previous: TryReport) -> None:
        """What the failed try teaches: its typed failure, where placed objects ended, the running skill."""
        assert self.world is not None
        failure = previous.failure
        if failure is not None and failure.reason is FailureReason.UNREACHABLE and failure.subject:
            self.lessons.push_instead.add(failure.subject)
        taught = self.lessons.learn(previous, GRASPS_PER_PICK, self._placements)
        running = self.skill or self.last
        while isinstance(running, Sequence):
            running = running.running
        end = World(self.world.opening)
        end.update(previous.last_state)
        if isinstance(running, Reflects) and previous.last_state:
            running.reflect(end, self.lessons)
        elif running is not None and not taught:
            self.lessons.careful(previous, type(running).__name__)


def covers(task: str) -> bool:
    return True  # whether every predicate has a skill is known at reset, from the goal
