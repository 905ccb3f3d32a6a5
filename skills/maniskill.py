"""The scripted agent on ManiSkill3's tabletop tasks: skills chosen from the instruction and state.

Nothing here knows a task id: `faea.skills.tabletop` reads the instruction, the
state's field names, the geometry and `goal.success` at reset. `covers` answers from the task's
catalogued instruction alone (what `faea tasks` shows): whether its words name a skill.
"""

from __future__ import annotations

from faea.skills.tabletop import TabletopStrategy
from faea.skills.tabletop import covers as covers_instruction


def covers(task: str, instruction: str) -> bool:
    return covers_instruction(instruction)


def maniskill_strategy(task: str) -> TabletopStrategy:
    """The skill-based strategy (the task id only names the run; the plan is made at reset)."""
    return TabletopStrategy(task)
