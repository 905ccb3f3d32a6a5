"""One skill call played as primitive `step` calls over `Tools`, and its result (`SkillResult`).

A skill call names things as `reset`'s geometry and structured goal name them. `library.build` makes
the skill from the world as it is when the call starts; `run_skill` plays it until it is done or
gives up, with a typed reason (`faea.contract.skills.FailureReason`). The server's skill tools
(`faea serve --tools skills`) run it in-process, as the session's own steps; the scripted agent over
the five primitives runs the same skills over MCP (`faea.skills.goals`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from faea.contract import ResetResult, StepResult
from faea.contract.skills import FailureReason, SkillResult
from faea.skills import move
from faea.skills.constants import OPEN
from faea.skills.failure import Failure
from faea.skills.lessons import Lessons, Reflects
from faea.skills.library import GRASPS_PER_PICK, Sequence, Skill, build
from faea.skills.plan import LET_GO
from faea.skills.tools import Tools, state_of
from faea.skills.world import LOOKS, NotSeen, World, remembered

MAX_STEP_CALLS = 60  # step calls one skill call may make (a pick makes 2-6, a drawer 10-15)
SETTLE_HOLDS = 3  # after letting go, the hand holds still this many times at most while anything is `moving`
SETTLE_STEPS = 10  # ... this many control steps each


@dataclass
class SkillRun:
    """One skill call as it ran: its failure (None: done), and each step call's result."""

    failure: Failure | None = None
    results: list[StepResult] = field(default_factory=list)


def settled(world: World, run: SkillRun) -> bool:
    """Nothing moves any more, or the try is over (solved or out of steps): the check may follow."""
    if not world.state.get("moving"):
        return True
    return bool(run.results) and (run.results[-1].success or run.results[-1].steps_left <= 0)


async def run_skill(tools: Tools, world: World, skill: Skill, limit: int = MAX_STEP_CALLS) -> SkillRun:
    """Play `skill` over `tools` from `world` (reset's result and the state now) until it ends, the task
    succeeds, the try's steps run out, the call is stopped, or `limit` step calls are made."""
    run, looks = SkillRun(), 0
    while len(run.results) < limit:
        try:
            segments = skill.next_move(world)
        except NotSeen as missing:  # a pose no state has shown yet (a missed detection): look again
            looks += 1
            if looks > LOOKS:
                run.failure = Failure(FailureReason.UNKNOWN_NAME, f"no state showed {missing}", str(missing))
                return run
            world.update(remembered(world.state, state_of(await tools.get_obs())))
            continue
        if segments is None:
            run.failure = skill.failed  # None: it ran to its end
            return run
        result = await tools.step(segments)
        run.results.append(result)
        world.update(remembered(world.state, result.state))
        if result.stopped_by == "operator":
            run.failure = Failure(FailureReason.TRY_ENDED, "the operator ended this try (the live view)")
            return run
        if result.stopped_by:
            run.failure = Failure(FailureReason.STOPPED, f"the call was stopped ({result.stopped_by})")
            return run
        if result.success:
            return run
        if result.steps_left <= 0:
            run.failure = Failure(FailureReason.EPISODE_LIMIT, "the try's control steps ran out")
            return run
    run.failure = Failure(FailureReason.BLOCKED, f"the skill made {limit} step calls without finishing")
    return run


async def settle(tools: Tools, world: World, run: SkillRun) -> None:
    """A skill that let an object go ends once nothing moves: the check that follows sees the scene at rest."""
    for _ in range(SETTLE_HOLDS):
        if settled(world, run):
            return
        result = await tools.step([move(world.clip(world.hand), OPEN, SETTLE_STEPS)])
        run.results.append(result)
        world.update(remembered(world.state, result.state))


async def call_skill(
    tools: Tools, opening: ResetResult, skill: str, arguments: dict[str, str | list[str]], lessons: Lessons
) -> SkillResult:
    """One skill call from the state now, what it taught (`lessons`), and its `SkillResult`."""
    world = World(opening)
    observation = await tools.get_obs()
    world.update(remembered(opening.state, state_of(observation)))
    built = build(world, skill, arguments, lessons)
    if isinstance(built, Failure):
        run = SkillRun(failure=built)
    else:
        run = await run_skill(tools, world, built)
        if run.failure is None and skill in LET_GO:
            await settle(tools, world, run)
    if run.failure is not None:
        lessons.after_failure(run.failure, GRASPS_PER_PICK)
        if not isinstance(built, Failure):
            reflect(built, world, lessons)
    return await result_of(tools, world, skill, arguments, run, observation.t)


def reflect(skill: Skill, world: World, lessons: Lessons) -> None:
    """A skill that gave up reads the state it ended in and leaves its own lesson (`Reflects`), for the
    next call of it in this session."""
    while isinstance(skill, Sequence):
        running = skill.running
        if running is None:
            return
        skill = running
    if isinstance(skill, Reflects):
        skill.reflect(world, lessons)


async def result_of(
    tools: Tools, world: World, skill: str, arguments: dict[str, str | list[str]], run: SkillRun, t_before: int
) -> SkillResult:
    """The call's result: its outcome, the steps it ran, and the state after them."""
    fields: dict = {"skill": skill, "arguments": arguments, "outcome": "done" if run.failure is None else "failed"}
    if run.failure is not None:
        fields.update(reason=run.failure.reason, detail=run.failure.detail, next=run.failure.next)
        if run.failure.subject:
            fields["subject"] = run.failure.subject
    if run.results:
        last = run.results[-1]
        success, t, steps_left = last.success, last.t, last.steps_left
    else:
        success = (await tools.check_success()).success
        t = t_before
        steps_left = world.action.max_episode_steps - t
    stalled = sum(1 for r in run.results for s in (r.segments or [r]) if s.stalled)
    fields.update(step_calls=len(run.results), steps=sum(r.steps for r in run.results), success=success, t=t,
                  steps_left=steps_left, state={k: v for k, v in world.state.items() if k != "t"})  # fmt: skip
    if stalled:
        fields["stalled"] = stalled
    return SkillResult(**fields)
