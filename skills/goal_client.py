"""A task-agnostic client of the skill tier: reset's structured goal, predicate by predicate, as skill calls.

It knows no task. It reads the goal's predicates and the geometry, and makes the calls the skill
table gives for each (`faea.skills.plan`: pick then place, or one push where the object is not
graspable; one fixture skill per switch; a container the goal needs open, opened first), one
tool call each. Then `check_success` judges. A failed try is reflected on twice: the tier itself
remembers, within the session, the next grasp of an object and the next approach of a joint; the
client plans the next try from the typed failure (an object the hand could not reach is pushed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from faea.contract.skills import FailureReason
from faea.skills.lessons import Lessons
from faea.skills.mcp_tools import McpTools
from faea.skills.plan import plan
from faea.skills.world import World


@dataclass
class GoalRun:
    """How a goal went: solved or not, the tries, the skill calls made per predicate, and why it failed."""

    success: bool = False
    tries: int = 0
    success_step: int | None = None
    output_dir: str | None = None  # the session folder, where tries were filmed
    calls: list[dict[str, Any]] = field(default_factory=list)  # every skill call: try, predicate, tool, outcome
    failures: list[str] = field(default_factory=list)
    predicates: int = 0  # the goal's predicates (those the plan implied not counted)

    def calls_per_predicate(self, attempt: int) -> dict[str, int]:
        counts: dict[str, int] = {}
        for call in self.calls:
            if call["try"] == attempt:
                counts[call["predicate"]] = counts.get(call["predicate"], 0) + 1
        return counts


async def solve_goal(tools: McpTools, max_tries: int = 3, film: bool = False) -> GoalRun:
    """Play the goal's skill calls, try after try, until `check_success` says solved or the tries run out
    (`film`: each try recorded)."""
    run, lessons = GoalRun(), Lessons()
    for attempt in range(1, max_tries + 1):
        opening = await tools.reset()
        run.tries = attempt
        if film:
            started = await tools.record("start")
            run.output_dir = run.output_dir or str(Path(str(started.path)).parent.parent)
        world = World(opening)
        run.predicates = len(world.predicates)
        for planned in plan(world, lessons):
            result = await tools.skill(planned.call.tool, planned.call.arguments)
            run.calls.append({"try": attempt, "predicate": planned.predicate, "tool": planned.call.tool,
                              "outcome": result.outcome})  # fmt: skip
            if result.outcome == "failed":
                run.failures.append(f"try {attempt}: {planned.call.tool}({planned.call.arguments}) "
                                    f"{result.reason.value if result.reason else ''}: {result.detail}")  # fmt: skip
                if result.reason is FailureReason.UNREACHABLE and result.subject:
                    lessons.push_instead.add(result.subject)
                break
            if result.success:
                break
        verdict = await tools.check_success()
        if film:
            await tools.record("stop")
        if verdict.success:
            run.success, run.success_step = True, verdict.succeeded_at_step
            return run
        if tools.tries_left == 0:  # the server's --max-tries: no reset is left
            return run
    return run
