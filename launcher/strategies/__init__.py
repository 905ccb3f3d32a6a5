"""Scripted strategies: from the state a tool returned to the next `step` call.

A strategy sees only what the tools return (the `state` of reset/get_obs/step) and answers one
`Move` at a time. It is the embedded default agent, and a check that the tools are sufficient
and the action conversion faithful. One module per benchmark, imported when first asked for.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Protocol


@dataclass(frozen=True)
class Move:
    target: list[float]
    gripper: float
    max_steps: int
    tolerance: float | None = None

    def arguments(self) -> dict[str, Any]:
        return {
            "target": self.target,
            "gripper": self.gripper,
            "max_steps": self.max_steps,
            "tolerance": self.tolerance,
        }


class Strategy(Protocol):
    def next_move(self, state: dict[str, Any]) -> Move: ...


# benchmark -> "module:factory"; a factory takes the task id and returns a Strategy.
STRATEGIES: dict[str, str] = {
    "metaworld": "faea.launcher.strategies.metaworld:MetaWorldExpert",
    "fake": "faea.launcher.strategies.fake:FakePickPlace",
    "maniskill": "faea.launcher.strategies.maniskill:ManiSkillScripted",
    "libero": "faea.launcher.strategies.libero:LiberoPickPlace",
    "robosuite": "faea.launcher.strategies.libero:RobosuitePickPlace",
}


def strategy_for(benchmark: str, task: str) -> Strategy:
    try:
        module, factory = STRATEGIES[benchmark].split(":")
    except KeyError:
        raise KeyError(
            f"no scripted strategy for benchmark {benchmark!r}; have: {', '.join(sorted(STRATEGIES))}"
        ) from None
    return getattr(importlib.import_module(module), factory)(task)
