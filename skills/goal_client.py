"""A task-agnostic client of the skill tier: reset's structured goal, predicate by predicate, as skill calls.

It knows no task. It reads the goal's predicates (``["On", "bowl_1", "plate_1"]``, ``["Open",
"cabinet_top_region"]``, ...) and makes one skill call per switch predicate, and pick then place
(or one push, where the instruction says push) per placement, in the order `goals.ordered` gives
(open first, close last, stack bottom up). A container that a placement needs open and that no
predicate opens is opened first. Then `check_success` judges; a failed try is reflected on by the
tier itself (its next grasp of an object starts from the next candidate) and played again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from faea.skills import NoSkillError
from faea.skills.articulation import joint, joints_of, reached
from faea.skills.goals import ordered, regions
from faea.skills.mcp_tools import McpTools
from faea.skills.world import World

SWITCH_TOOLS = {"Open": "open", "Close": "close", "TurnOn": "turn_on", "TurnOff": "turn_off"}
PLACEMENTS = {"On": "on", "In": "in"}


@dataclass
class GoalRun:
    """How a goal went: solved or not, the tries, the skill calls made per predicate, and why it failed."""

    success: bool = False
    tries: int = 0
    success_step: int | None = None
    output_dir: str | None = None  # the session folder, where tries were filmed
    calls: list[dict[str, Any]] = field(default_factory=list)  # every skill call: try, predicate, tool, outcome
    failures: list[str] = field(default_factory=list)

    def calls_per_predicate(self, attempt: int) -> dict[str, int]:
        counts: dict[str, int] = {}
        for call in self.calls:
            if call["try"] == attempt:
                counts[call["predicate"]] = counts.get(call["predicate"], 0) + 1
        return counts


def skill_calls(opening: dict[str, Any]) -> list[tuple[str, str, dict[str, str]]]:
    """The skill calls for reset's goal, in order: (the predicate they serve, the tool, its arguments)."""
    world = World(opening)
    pushing = "push" in world.instruction.lower().split()
    calls: list[tuple[str, str, dict[str, str]]] = []
    opened: set[str] = set()
    predicates = ordered(world.goal.get("predicates", []))
    for head, *args in predicates:
        label = str([head, *args])
        if head in SWITCH_TOOLS and len(args) == 1:
            calls.append((label, SWITCH_TOOLS[head], {"fixture": args[0]}))
            opened.update([args[0]] if head == "Open" else [])
        elif head in PLACEMENTS and len(args) == 2:
            obj, target = args
            for fixture in sorted(_closed_containers(world, target) - opened):  # a predicate the goal implies
                calls.append((str(["Open", fixture]), "open", {"fixture": fixture}))
                opened.add(fixture)
            if pushing:
                calls.append((label, "push", {"object": obj, "target": target}))
            else:
                calls.append((label, "pick", {"object": obj}))
                calls.append((label, "place", {"object": obj, "target": target, "relation": PLACEMENTS[head]}))
        else:
            raise NoSkillError(
                f"no skill tool brings about the goal {[head, *args]}; set ANTHROPIC_API_KEY to run Claude on it"
            )
    return calls


def _closed_containers(world: World, target: str) -> set[str]:
    """The fixtures whose closed joint keeps `target` (a region inside a drawer or cabinet) shut."""
    if target not in regions(world):
        return set()
    return {target for j in joints_of(world, target) if "open" in joint(world, j) and not reached(world, j, "open")}


async def solve_goal(tools: McpTools, max_tries: int = 3, film: bool = False) -> GoalRun:
    """Play the goal's skill calls, try after try, until `check_success` says solved or the tries run out
    (`film`: each try recorded)."""
    run = GoalRun()
    for attempt in range(1, max_tries + 1):
        opening = await tools.reset()
        run.tries = attempt
        if film:
            started = await tools.record("start")
            run.output_dir = run.output_dir or str(Path(started["path"]).parent.parent)
        for predicate, tool, arguments in skill_calls(opening):
            result = await tools.call(tool, arguments)
            run.calls.append({"try": attempt, "predicate": predicate, "tool": tool, "outcome": result["outcome"]})
            if result["outcome"] == "failed":
                run.failures.append(f"try {attempt}: {tool}({arguments}) {result['reason']}: {result['detail']}")
                break
            if result["success"]:
                break
        verdict = await tools.check_success()
        if film:
            await tools.record("stop")
        if verdict["success"]:
            run.success, run.success_step = True, verdict["succeeded_at_step"]
            return run
        if tools.tries_left == 0:  # the server's --max-tries: no reset is left
            return run
    return run
