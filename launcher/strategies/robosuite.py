"""The scripted agent on robosuite's tasks: the tabletop skills, plus the door and wiping skills."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from faea.launcher.strategies.handling import Lessons
from faea.launcher.strategies.tabletop import TabletopStrategy
from faea.launcher.strategies.tabletop import covers as covers_instruction
from faea.launcher.strategies.world import World

BUILDERS: dict[str, Callable[[World, list[str], Lessons], list[Any]]] = {}


def _instruction(task: str) -> str | None:
    from faea.adapters.registry import get_benchmark

    return next((t.instruction for t in get_benchmark("robosuite").tasks() if t.id == task), None)


def covers(task: str) -> bool:
    instruction = _instruction(task)
    return instruction is not None and covers_instruction(instruction)


def RobosuiteScripted(task: str) -> TabletopStrategy:
    return TabletopStrategy(task)
