"""Scripted strategies: from what the tools returned to the next `step` call.

A strategy sees only what the tools return: the reset result (instruction, action space, scene
geometry, goal, state) and then each state `step` returns. It answers one `Move` at a time. It is
the embedded default agent, and a check that the tools are sufficient and the action conversion
faithful. One module per benchmark, imported when first asked for.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Protocol

from faea.contract.errors import UnknownNameError
from faea.skills.failure import Failure


class NoSkillError(UnknownNameError):
    """The scripted agent has no skill for this task's goal; the message names the goal."""


@dataclass(frozen=True)
class Move:
    """One `step` call: a segment, optionally followed by waypoints (further segments)."""

    target: list[float]
    gripper: float
    max_steps: int
    tolerance: float | None = None
    orientation: list[float] | None = None
    waypoints: list[Move] = field(default_factory=list)
    angle_tolerance: float | None = None

    def segment(self) -> dict[str, Any]:
        arguments: dict[str, Any] = {"target": self.target, "gripper": self.gripper, "max_steps": self.max_steps}
        if self.tolerance is not None:
            arguments["tolerance"] = self.tolerance
        if self.orientation is not None:
            arguments["orientation"] = self.orientation
            if self.angle_tolerance is not None:
                arguments["angle_tolerance"] = self.angle_tolerance
        return arguments

    def arguments(self) -> dict[str, Any]:
        arguments = self.segment()
        if self.waypoints:
            arguments["waypoints"] = [w.segment() for w in self.waypoints]
        return arguments


@dataclass(frozen=True)
class TryReport:
    """How a try went, as the agent saw it (for reflection before the next try)."""

    attempt: int
    success: bool
    steps: int
    last_state: dict[str, Any]
    reason: str = ""  # why it failed, as far as the agent can tell
    success_step: int | None = None
    failure: Failure | None = None  # the typed reason, where the plan gave up (None: another cause, or success)


class Strategy(Protocol):
    def start(self, opening: dict[str, Any], attempt: int, previous: TryReport | None) -> None:
        """A new try has begun (`opening` is reset's result); `previous` is the try before, if any."""

    def next_move(self, state: dict[str, Any]) -> Move | None:
        """The next step call, or None when this try has nothing more to do."""

    @property
    def failure(self) -> Failure | None:
        """Why this try's plan gave up, once it has: a typed reason (`Failure.reason`), the object or
        joint it is about, and the words (`str()` of it); None while it runs, or when it ran to its end."""

    @property
    def notes(self) -> list[str]:
        """What reflection changed between tries, one line per lesson (the run's record keeps them)."""


# benchmark -> "module:factory"; a factory takes the task id and returns a Strategy.
STRATEGIES: dict[str, str] = {
    "metaworld": "faea.skills.metaworld:MetaWorldExpert",
    "fake": "faea.skills.fake:FakePickPlace",
    "maniskill": "faea.skills.maniskill:maniskill_strategy",
    "libero": "faea.skills.goals:GoalStrategy",
    "robosuite": "faea.skills.robosuite:robosuite_strategy",
}
# benchmark -> "module:function"; the function tells whether a task id is covered.
COVERAGE: dict[str, str] = {
    "metaworld": "faea.skills.metaworld:covers",
    "fake": "faea.skills.fake:covers",
    "maniskill": "faea.skills.maniskill:covers",
    "libero": "faea.skills.goals:covers",
    "robosuite": "faea.skills.robosuite:covers",
}


def _load(table: dict[str, str], benchmark: str) -> Any:
    try:
        module, name = table[benchmark].split(":")
    except KeyError:
        raise NoSkillError(
            f"no scripted strategy for benchmark {benchmark!r}; have: {', '.join(sorted(table))}"
        ) from None
    return getattr(importlib.import_module(module), name)


def strategy_for(benchmark: str, task: str) -> Strategy:
    """The scripted strategy for a task; `NoSkillError` when there is none."""
    return _load(STRATEGIES, benchmark)(task)


def covers(benchmark: str, task: str, instruction: str) -> bool:
    """Whether the scripted agent has a strategy for this task, as far as its id and its catalogued
    instruction tell (the plan itself is made at reset, from the structured goal and the state)."""
    try:
        return bool(_load(COVERAGE, benchmark)(task, instruction))
    except NoSkillError:
        return False
