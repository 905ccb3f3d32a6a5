"""From a goal to skill calls: the skill table (`faea.contract.skills.skill_calls`) over the goal's
predicates, in an order that works, with the calls the goal implies. No task name, no instruction:
the predicates, the geometry and the state.

- Order: a tool to hold first, then switches and opening, the placements, closing last; an object
  goes onto another only once that other is where it goes (stack bottom up, a lintel on its posts).
- Implied: a container a placement needs open, and that no predicate opens, is opened first (the
  call is counted as its own predicate); what stands where that container, opened, will reach over
  it (a bowl under a drawer) is first set down clear of it; a pick of what the hand holds is left out.
- Lessons (`Lessons.push_instead`): an object the hand could not take on an earlier try is pushed.
"""

from __future__ import annotations

from dataclasses import dataclass

from faea.contract.goals import Predicate, PredicateName
from faea.contract.skills import PLACEMENTS, SkillCall, skill_calls
from faea.skills import NoSkillError
from faea.skills.articulation import joint, joints_of, reached
from faea.skills.clearing import in_the_way
from faea.skills.lessons import Lessons
from faea.skills.world import World

P = PredicateName
ORDER = {P.HOLDING: 0, P.OPEN: 1, P.TURN_ON: 2, P.TURN_OFF: 2, P.PRESS: 2, P.CLOSE: 5, P.HAND_AT: 4}
LET_GO = ("place", "push", "insert", "upright")  # calls after which the hand holds nothing it picked


@dataclass(frozen=True)
class PlannedCall:
    """One skill call and the predicate it serves (`implied` when the goal implies it)."""

    predicate: str
    call: SkillCall
    implied: bool = False


def ordered(predicates: list[Predicate]) -> list[Predicate]:
    """`ORDER` (placements between opening and closing), and an object goes onto another only after
    that other has been put where it goes (a bowl onto a bowl once that one is in the tray: carrying
    the lower one would spill the upper)."""
    moved = {p.object: p for p in predicates if p.name in (*PLACEMENTS, P.INSERTED) and p.object}

    def depth(predicate: Predicate, seen: tuple[str, ...] = ()) -> int:
        targets = predicate.target if isinstance(predicate.target, list) else [predicate.target]
        below = [t for t in targets if t in moved and t not in seen]
        if predicate.name not in (*PLACEMENTS, P.INSERTED) or not below:
            return 0
        return 1 + max(depth(moved[t], (*seen, *below)) for t in below)

    return sorted(predicates, key=lambda p: (ORDER.get(p.name, 3), depth(p)))


def closed_containers(world: World, target: str | list[str] | None) -> list[str]:
    """The regions whose closed joint keeps `target` (a region inside a drawer or cabinet) shut."""
    if not isinstance(target, str) or target not in world.regions():
        return []
    shut = [j for j in joints_of(world, target) if joint(world, j).open and not reached(world, j, "open")]
    return [target] if shut else []


def reachable(world: World, target: str | list[str] | None) -> bool:
    """Whether the hand reaches the target (a region or point not marked ``reachable: false``)."""
    region = world.regions().get(target) if isinstance(target, str) else None
    return region is None or region.reachable is not False


def plan(world: World, lessons: Lessons | None = None) -> list[PlannedCall]:
    """The skill calls for reset's goal, in order; `NoSkillError` where the goal is not stated."""
    if not world.predicates:
        why = world.goal.unstated or "reset gives no structured goal"
        raise NoSkillError(f"no skill plan for this task: {why}; set ANTHROPIC_API_KEY to run Claude on it")
    lessons = lessons or Lessons()
    calls: list[PlannedCall] = []
    opened: set[str] = set()
    holding: str | None = None
    for predicate in ordered(world.predicates):
        label = str(predicate)
        if predicate.name is P.OPEN and predicate.fixture:
            calls += _set_aside(world, predicate.fixture)
            opened.add(predicate.fixture)
        if predicate.name in PLACEMENTS:
            for fixture in [f for f in closed_containers(world, predicate.target) if f not in opened]:
                calls += _set_aside(world, fixture)
                calls.append(
                    PlannedCall(str(Predicate.of(P.OPEN, fixture)), SkillCall("open", {"fixture": fixture}), True)
                )
                opened.add(fixture)
        graspable = predicate.object is None or world.graspable(predicate.object)
        pushed = predicate.object in lessons.push_instead
        for call in skill_calls(predicate, graspable and not pushed, reachable(world, predicate.target)):
            if call.tool == "pick" and call.arguments["object"] == holding:
                continue  # already in the hand (a tool it holds on)
            calls.append(PlannedCall(label, call))
            if call.tool == "pick":
                holding = str(call.arguments["object"])
            elif call.tool in LET_GO and call.arguments.get("object") == holding:
                holding = None
    return calls


def _set_aside(world: World, fixture: str) -> list[PlannedCall]:
    """Before a container opens: what the goal puts in it and that stands where it will reach over, moved
    clear of it (one call, counted as a predicate of its own: the object pushed along the table)."""
    calls = []
    for predicate in world.predicates:
        obj = predicate.object
        if predicate.name in PLACEMENTS and predicate.target == fixture and obj and in_the_way(world, obj, fixture):
            aside = SkillCall("place", {"object": obj, "target": fixture, "relation": "aside"})  # pushed clear
            calls.append(PlannedCall(f"Aside({obj}, {fixture})", aside, True))
    return calls
