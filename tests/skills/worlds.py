"""Worlds built by hand for the skill tests: reset results (the contract's `ResetResult`) with only what
a test says, the rest filled with plain defaults (no simulator)."""

from __future__ import annotations

from typing import Any

from faea.contract import Goal, ResetResult
from faea.contract.goals import Predicate
from faea.skills.world import World

ACTION = {"frame": "a hand-built world", "control_hz": 20.0, "max_episode_steps": 300}


def reset_result(
    action: dict[str, Any],
    geometry: dict[str, Any] | None = None,
    state: dict[str, Any] | None = None,
    instruction: str = "",
    goal: list[Predicate | tuple[Any, ...]] | dict[str, Any] | None = None,
) -> ResetResult:
    """A reset result: the action space's fields as given (frame, rate and step limit by default)."""
    if isinstance(goal, list):
        goal = {"predicates": [p if isinstance(p, Predicate) else Predicate.of(*p) for p in goal]}
    return ResetResult.model_validate(
        {
            "try": 1,
            "task": "hand-built",
            "instruction": instruction,
            "seed": 0,
            "action": {**ACTION, **action},
            "cameras": [],
            "geometry": geometry or {},
            "goal": goal,
            "state": state or {},
        }
    )


def world(
    action: dict[str, Any],
    geometry: dict[str, Any] | None = None,
    state: dict[str, Any] | None = None,
    instruction: str = "",
    goal: list[Predicate | tuple[Any, ...]] | dict[str, Any] | None = None,
) -> World:
    return World(reset_result(action, geometry, state, instruction, goal))


def with_goal(base: World, *predicates: tuple[Any, ...]) -> World:
    """`base`'s world with this goal instead (the state as it is now)."""
    goal = Goal(predicates=[Predicate.of(*p) for p in predicates])
    opening = base.opening.model_copy(update={"goal": goal})
    rebuilt = World(opening)
    rebuilt.update(base.state)
    return rebuilt
