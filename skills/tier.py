"""The skill tier: one skill call (pick, place, open, ...) played as primitive `step` calls.

A skill call names things as `reset`'s geometry and structured goal name them. `skill_for` builds
the skill from the library (the skills the scripted agent composes for LIBERO goals) and
`run_skill` plays it over `Tools` until it is done or gives up, with a typed reason
(`faea.contract.skills.FailureReason`). The server's skill tools (`faea serve --tools skills`) run
it in-process: one logged call, its control steps counted in the try and recorded in the episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from faea.contract.skills import FailureReason
from faea.skills import Move
from faea.skills.agent import LOOKS, remembered
from faea.skills.articulation import MoveJoint, Turn, is_knob, joint, joints_of, reached
from faea.skills.failure import Failure
from faea.skills.goals import fills, place_target, region_long_side, region_room, regions
from faea.skills.pick_place import OPEN, Pick, Place, Sequence
from faea.skills.pushing import Push
from faea.skills.tools import Tools
from faea.skills.world import NotSeen, World

SKILLS: tuple[str, ...] = ("pick", "place", "open", "close", "turn_on", "turn_off", "push")
TOWARD = {"open": "open", "close": "closed", "turn_on": "on", "turn_off": "off"}  # a fixture skill's range
GRASPS_PER_PICK = 3  # grasp candidates one pick call tries; the next call starts from the next one
MAX_STEP_CALLS = 60  # step calls one skill call may make (a pick makes 2-6, a drawer 10-15)
HELD_REACH = 0.05  # a held object's box centre lies within its largest half-extent plus this of the hand
HELD_RAISED = 0.01  # ... and its bottom at least this above where it rested at reset
SETTLE_HOLDS = (
    3  # after letting go, the hand holds still this many times at most while the state lists anything `moving`
)
SETTLE_STEPS = 10  # ... this many control steps each


class Skill(Protocol):
    """A skill of the library: the next step call from the world, until None; `failed` once it gives up."""

    failed: Failure | None

    def next_move(self, world: World) -> Move | None: ...


@dataclass
class Memory:
    """What earlier skill calls of this try taught: where the next grasp of an object starts, how
    many approaches a joint has had (odd ones come at its handle with the hand turned)."""

    grasp_start: dict[str, int] = field(default_factory=dict)
    joint_approach: dict[str, int] = field(default_factory=dict)

    def learn(self, skill: str, arguments: dict[str, str], failure: Failure) -> None:
        if skill == "pick" and failure.reason is FailureReason.GRASP_MISSED:
            name = arguments["object"]
            self.grasp_start[name] = self.grasp_start.get(name, 0) + GRASPS_PER_PICK
        elif failure.reason is FailureReason.JOINT_SHORT and failure.subject:
            self.joint_approach[failure.subject] = self.joint_approach.get(failure.subject, 0) + 1


def movable(world: World) -> list[str]:
    """The objects a skill can move: listed in the geometry, with a pose in the state."""
    return [name for name in world.objects() if f"{name}_pos" in world.state]


def fixtures(world: World, toward: str | None = None) -> list[str]:
    """The things a fixture skill can name: regions with joints, and objects that own joints
    (with `toward`, only those with a joint that has that range)."""
    joints = world.geometry.get("joints", {})
    names = {r for r, entry in regions(world).items() if entry.get("joints")}
    names |= {entry["of"] for entry in joints.values() if entry.get("of")}
    if toward is None:
        return sorted(names)
    return sorted(n for n in names if any(toward in joint(world, j) for j in joints_of(world, n)))


def held(world: World, name: str) -> bool:
    """Whether the object hangs in the hand: the fingers stopped on something, its box is at the hand,
    and it is raised off where it rested at reset."""
    if world.gripper_gap() <= 0.002:
        return False
    box, rested = world.box(name), World(world.opening).box(name)
    near = float(np.linalg.norm(box.center - world.hand)) <= float(np.max(box.half)) + HELD_REACH
    return near and box.bottom > rested.bottom + HELD_RAISED


def _unknown(kind: str, name: str, valid: list[str]) -> Failure:
    listed = ", ".join(valid) if valid else "none"
    return Failure(FailureReason.UNKNOWN_NAME, f"no {kind} named {name!r} in this scene; valid: {listed}", name)


def skill_for(world: World, skill: str, arguments: dict[str, str], memory: Memory) -> Skill | Failure:
    """The library skill for one call, or the `Failure` that says why there is none."""
    if skill == "pick":
        return _pick(world, arguments["object"], memory)
    if skill == "place":
        return _place(world, arguments["object"], arguments["target"], arguments.get("relation", "on"))
    if skill == "push":
        return _push(world, arguments["object"], arguments["target"])
    return _fixture(world, skill, arguments["fixture"], memory)


def _pick(world: World, name: str, memory: Memory) -> Skill | Failure:
    if name not in movable(world):
        return _unknown("movable object", name, movable(world))
    return Pick(name, GRASPS_PER_PICK, attempt=memory.grasp_start.get(name, 0))


def _target_failure(world: World, name: str, target: str) -> Failure | None:
    if name not in movable(world):
        return _unknown("movable object", name, movable(world))
    if target == name:
        return Failure(FailureReason.UNKNOWN_NAME, f"{name} cannot go on or in itself: name another target", name)
    if target not in regions(world) and target not in world.objects():
        return _unknown("region or object", target, sorted({*regions(world), *world.objects()} - {name}))
    return None


def _place(world: World, name: str, target: str, relation: str) -> Skill | Failure:
    failure = _target_failure(world, name, target)
    if failure is not None:
        return failure
    if not held(world, name):
        return Failure(FailureReason.NOT_HELD, f"{name} is not in the hand: pick it first", name)
    in_region = target in regions(world)
    for j in joints_of(world, target) if in_region else []:  # a region inside a shut drawer or door
        if "closed" in joint(world, j) and reached(world, j, "closed"):
            return Failure(FailureReason.BLOCKED, f"{target} is closed ({j}): open({target!r}) first", j)
    head = "In" if relation == "in" else "On"
    spot = _spot(world, name, target)
    align = (lambda w: region_long_side(w, target)) if in_region else None
    room = (lambda w: region_room(w, target)) if in_region else None
    snug = head == "In" and in_region and fills(world, name, target)
    return Place(name, lambda w: place_target(w, head, target, name, spot), align, None, snug=snug, room=room)


def _spot(world: World, name: str, target: str) -> tuple[int, int]:
    """Where the goal puts several objects on or in one target, each goes to its own share of it:
    (this object's index among them, how many); (0, 1) otherwise."""
    sharing = [
        p[1] for p in world.goal.get("predicates", []) if p[0] in ("On", "In") and len(p) == 3 and p[2] == target
    ]
    return (sharing.index(name), len(sharing)) if name in sharing else (0, 1)


def _push(world: World, name: str, target: str) -> Skill | Failure:
    failure = _target_failure(world, name, target)
    if failure is not None:
        return failure
    return Push(name, lambda w: place_target(w, "On", target, name))


def _fixture(world: World, skill: str, fixture: str, memory: Memory) -> Skill | Failure:
    toward = TOWARD[skill]
    if not fixtures(world):
        return Failure(FailureReason.NO_SUCH_FIXTURE, "this scene has no articulated fixture (reset lists no joints)")
    names = [j for j in joints_of(world, fixture) if toward in joint(world, j)]
    if not names:
        valid = ", ".join(fixtures(world, toward)) or "none"
        why = (
            f"{fixture!r} has no joint with an {toward!r} range"
            if joints_of(world, fixture)
            else f"no fixture {fixture!r}"
        )
        return Failure(FailureReason.NO_SUCH_FIXTURE, f"{why}; fixtures that can be {toward}: {valid}", fixture)
    chosen = names if skill in ("close", "turn_off") else names[:1]  # every joint must get there; one suffices
    return Sequence(
        [
            Turn(j, toward) if is_knob(world, j) else MoveJoint(j, toward, approaches=memory.joint_approach.get(j, 0))
            for j in chosen
        ]
    )


@dataclass
class SkillRun:
    """One skill call as it ran: its failure (None: done), and each step call's result."""

    failure: Failure | None = None
    results: list[dict[str, Any]] = field(default_factory=list)


async def run_skill(tools: Tools, world: World, skill: Skill, limit: int = MAX_STEP_CALLS) -> SkillRun:
    """Play `skill` over `tools` from `world` (reset's result and the state now) until it ends, the task
    succeeds, the try's steps run out, the call is stopped, or `limit` step calls are made."""
    run, looks = SkillRun(), 0
    while len(run.results) < limit:
        try:
            move = skill.next_move(world)
        except NotSeen as missing:  # a pose no state has shown yet (a missed detection): look again
            looks += 1
            if looks > LOOKS:
                run.failure = Failure(FailureReason.UNKNOWN_NAME, f"no state showed {missing}", str(missing))
                return run
            world.update(remembered(world.state, await tools.get_obs()))
            continue
        if move is None:
            run.failure = skill.failed  # None: it ran to its end
            if run.failure is None and isinstance(skill, Place | Push):
                await _settle(tools, world, run)
            return run
        result = await tools.step(move.arguments())
        run.results.append(result)
        world.update(remembered(world.state, result["state"]))
        if result.get("stopped_by") == "operator":
            run.failure = Failure(FailureReason.TRY_ENDED, "the operator ended this try (the live view)")
            return run
        if result.get("stopped_by"):
            run.failure = Failure(FailureReason.STOPPED, f"the call was stopped ({result['stopped_by']})")
            return run
        if result["success"]:
            return run
        if result["steps_left"] <= 0:
            run.failure = Failure(FailureReason.EPISODE_LIMIT, "the try's control steps ran out")
            return run
    run.failure = Failure(FailureReason.BLOCKED, f"the skill made {limit} step calls without finishing")
    return run


async def _settle(tools: Tools, world: World, run: SkillRun) -> None:
    """A skill that let an object go ends once nothing moves: the check that follows sees the scene at rest."""
    for _ in range(SETTLE_HOLDS):
        if not world.state.get("moving") or (
            run.results and (run.results[-1]["success"] or run.results[-1]["steps_left"] <= 0)
        ):
            return
        result = await tools.step(Move(world.clip(world.hand), OPEN, SETTLE_STEPS).arguments())
        run.results.append(result)
        world.update(remembered(world.state, result["state"]))


async def call_skill(
    tools: Tools, opening: dict[str, Any], skill: str, arguments: dict[str, str], memory: Memory
) -> dict[str, Any]:
    """One skill call from the state now: the `SkillResult` payload (`faea.contract.skills`)."""
    world = World(opening)
    world.update(remembered(opening["state"], await tools.get_obs()))
    built = skill_for(world, skill, arguments, memory)
    run = SkillRun(failure=built) if isinstance(built, Failure) else await run_skill(tools, world, built)
    if run.failure is not None:
        memory.learn(skill, arguments, run.failure)
    return await _payload(tools, world, skill, arguments, run)


async def _payload(tools: Tools, world: World, skill: str, arguments: dict[str, str], run: SkillRun) -> dict[str, Any]:
    payload: dict[str, Any] = {
        "skill": skill,
        "arguments": arguments,
        "outcome": "done" if run.failure is None else "failed",
    }
    if run.failure is not None:
        payload.update(reason=run.failure.reason.value, detail=run.failure.detail, next=run.failure.next)
    if run.results:
        last = run.results[-1]
        success, t, steps_left = last["success"], last["t"], last["steps_left"]
    else:
        success = bool((await tools.check_success())["success"])
        t = int(world.state.get("t", 0))
        steps_left = int(world.action["max_episode_steps"]) - t
    segments = [s for r in run.results for s in r.get("segments") or [_summary(r)]]
    payload.update(
        step_calls=len(run.results),
        steps=sum(r["steps"] for r in run.results),
        segments=segments,
        success=success,
        t=t,
        steps_left=steps_left,
        state={k: v for k, v in world.state.items() if k != "t"},
    )
    return payload


def _summary(result: dict[str, Any]) -> dict[str, Any]:
    """A step call without waypoints as one segment's summary."""
    keys = ("steps", "reached", "distance", "angle_error", "stalled", "safety", "clipped_target")
    return {k: result[k] for k in keys if result.get(k) is not None}
