"""The scripted agent on ManiSkill3's tabletop tasks: skills chosen from the instruction and state.

Nothing here knows a task id: `faea.launcher.strategies.tabletop` reads the instruction, the
state's field names, the geometry and `goal.success` at reset. `covers` answers from the task's
catalogued instruction alone (what `faea tasks` shows): whether its words name a skill.
"""

from __future__ import annotations

from faea.launcher.strategies.tabletop import TabletopStrategy
from faea.launcher.strategies.tabletop import covers as covers_instruction


def _instruction(task: str) -> str | None:
    from faea.adapters.registry import get_benchmark

    return next((t.instruction for t in get_benchmark("maniskill").tasks() if t.id == task), None)


def covers(task: str) -> bool:
    instruction = _instruction(task)
    return instruction is not None and covers_instruction(instruction)


def maniskill_strategy(task: str) -> TabletopStrategy:
    """The skill-based strategy (the task id only names the run; the plan is made at reset)."""
    return TabletopStrategy(task)
