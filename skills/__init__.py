"""Scripted strategies: from what the tools returned to the next `step` call.

A strategy sees only what the tools return: the reset result (action space, scene geometry, goal,
state) and then each state `step` returns. It answers one step call (a `Chain` of segments) at a time. It is
the embedded default agent, and a check that the tools are sufficient and the action conversion
faithful. One module per benchmark, imported when first asked for.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Protocol

from faea.contract import ResetResult
from faea.contract.errors import UnknownNameError
from faea.contract.segment import Segment
from faea.skills.failure import Failure


class NoSkillError(UnknownNameError):
    """The scripted agent has no skill for this task's goal; the message names the goal."""


Chain = list[Segment]  # one `step` call: its segments in order (the first is step's own arguments, the rest waypoints)


def move(
    target: Any,
    gripper: float,
    max_steps: int,
    tolerance: float | None = None,
    orientation: list[float] | None = None,
    angle_tolerance: float | None = None,
) -> Segment:
    """One motion segment (the contract's `Segment`, checked as it is made): hold `target` with `gripper`
    for up to `max_steps` control steps, ending within `tolerance` (and `angle_tolerance` of `orientation`)."""
    return Segment(
        target=[float(v) for v in target],
        gripper=float(gripper),
        max_steps=int(max_steps),
        tolerance=tolerance,
        orientation=orientation,
        angle_tolerance=angle_tolerance if orientation is not None else None,
    )


def chain(*parts: Segment | list[Any]) -> Chain:
    """One step call running the segments of `parts` in order (lists of segments, nested or not, flattened)."""
    out: Chain = []
    for part in parts:
        if isinstance(part, Segment):
            out.append(part)
        else:
            out += chain(*part)
    return out


def step_arguments(segments: Chain) -> dict[str, Any]:
    """`step`'s arguments for a chain: the first segment's fields, the rest as its waypoints."""
    first, *rest = (s.model_dump(mode="json", exclude_none=True) for s in segments)
    return {**first, "waypoints": rest} if rest else first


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
    def start(self, opening: ResetResult, attempt: int, previous: TryReport | None) -> None:
        """A new try has begun (`opening` is reset's result); `previous` is the try before, if any."""

    def next_move(self, state: dict[str, Any]) -> Chain | None:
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
    "maniskill": "faea.skills.goals:GoalStrategy",
    "libero": "faea.skills.goals:GoalStrategy",
    "robosuite": "faea.skills.goals:GoalStrategy",
}
# benchmark -> "module:function"; the function tells from the task id whether it is covered.
COVERAGE: dict[str, str] = {
    "metaworld": "faea.skills.metaworld:covers",
    "fake": "faea.skills.fake:covers",
    "maniskill": "faea.skills.goals:covers",
    "libero": "faea.skills.goals:covers",
    "robosuite": "faea.skills.goals:covers",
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


def covers(benchmark: str, task: str, _instruction: str = "") -> bool:
    """Whether the scripted agent has a strategy for this task, as far as its id tells (the instruction is
    not read: the plan is made at reset, from the structured goal and the state)."""
    try:
        return bool(_load(COVERAGE, benchmark)(task))
    except NoSkillError:
        return False
