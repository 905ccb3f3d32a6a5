"""The skill tier (`faea serve --tools skills`): skill tools beside the five primitives.

Each skill tool runs a skill of the library (`faea.skills.runner`) in-process, as primitive `step`
calls on the caller's own session (`SessionTools`): one logged call, its control steps counted in the
try's limit and recorded in the episode (so replay re-runs them), the task judged by the benchmark as
after any step. It returns a typed outcome (`faea.contract.skills.SkillResult`): done, or failed with
a reason and what to try next. The skill table (which calls bring each goal predicate about) is the
resource ``faea://skills/table``.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Annotated, Any, TypeVar

from mcp.server.mcpserver import Context
from mcp_types import CallToolResult
from pydantic import Field

from faea.contract import Observation, StepResult, SuccessResult
from faea.contract.segment import Segment
from faea.contract.skills import Relation, SkillResult, table_markdown
from faea.server.mcp.results import typed
from faea.server.mcp.tool_calls import run_call
from faea.server.mcp.tools import Registered
from faea.server.session.session import SessionError, SimSession
from faea.skills.lessons import Lessons
from faea.skills.runner import call_skill

NOTICES = ("cancelled_calls", "operator_notes")  # what a result tells once: gathered for the skill's result
Told = TypeVar("Told", Observation, StepResult, SuccessResult)
TABLE_URI = "faea://skills/table"

Name = Annotated[str, Field(min_length=1, max_length=200)]
ObjectName = Annotated[str, Field(min_length=1, max_length=200, description="an object, as reset's geometry names it")]
Target = Annotated[
    Name | Annotated[list[Name], Field(min_length=1, max_length=4)],
    Field(description="a region, goal point or object as reset names it (on: a list, to rest on all of them)"),
]
Fixture = Annotated[
    str, Field(min_length=1, max_length=200, description="a fixture (or its region) as reset's goal names it")
]


class SessionTools:
    """`faea.skills.tools.Tools` over a session, in-process: the skill's step calls are the session's own
    steps, inside the skill tool's call. What a result tells once (cancelled calls, operator notes) is
    gathered here for the skill's own result."""

    def __init__(self, session: SimSession) -> None:
        self.session = session
        self.notices: dict[str, list[Any]] = {}
        self.steps = 0  # control steps the skill's step calls ran so far

    def _told(self, result: Told) -> Told:
        """`result` without what it tells once, which is kept for the skill's own result."""
        told = [key for key in NOTICES if key in result.model_fields_set]
        if not told:
            return result
        for key in told:
            self.notices.setdefault(key, []).extend(getattr(result, key))
        return type(result).model_validate(result.model_dump(exclude_unset=True, exclude=set(told)))

    async def reset(self, seed: int | None = None) -> Any:
        raise SessionError("a skill does not reset the try: call reset yourself")

    async def get_obs(self) -> Observation:
        observation, _ = await self.session.get_obs(None, 16, 16)
        return self._told(observation)

    async def step(self, segments: list[Segment]) -> StepResult:
        if self.session.call.interrupted:  # cancelled between two of the skill's steps: run no more
            raise SessionError("the skill was cancelled by its client")
        result = self._told(await self.session.step(list(segments)))
        self.steps += result.steps
        # What the skill call did so far, for its notice if its client cancels it (not one step's share).
        self.session.call.summary = {"steps_run": self.steps, "t": result.t}
        return result

    async def check_success(self) -> SuccessResult:
        return self._told(await self.session.check_success())


async def play(session: SimSession, skill: str, arguments: dict[str, Any]) -> dict[str, Any]:
    """One skill call on the session's running try: the `SkillResult` payload."""
    current = session.current_try().movable()
    if session.skill_memory is None:
        session.skill_memory = Lessons()  # what the tier's calls taught, across this session's tries
    tools = SessionTools(session)
    assert current.opening is not None  # every try starts at a reset
    result = await call_skill(tools, current.opening, skill, dict(arguments), session.skill_memory)
    return {**result.dumped(), **tools.notices}


async def skill_call(ctx: Context, skill: str, arguments: dict[str, Any]) -> CallToolResult:
    """One skill tool's call: the skill run on the caller's session, its `SkillResult`."""

    async def body(session: SimSession) -> CallToolResult:
        return typed(SkillResult, await play(session, skill, arguments))

    return await run_call(ctx, skill, arguments, body)


async def pick(ctx: Context, object: ObjectName) -> Annotated[CallToolResult, SkillResult]:
    """Grasp an object and lift it clear (a further call tries the next grasp)."""
    return await skill_call(ctx, "pick", {"object": object})


async def place(
    ctx: Context,
    object: ObjectName,
    target: Target,
    relation: Annotated[Relation, Field(description="the goal predicate's name in lower case")] = "on",
) -> Annotated[CallToolResult, SkillResult]:
    """Carry the held object to the target and set it there (at a point in the air, or above: held
    there); pick it first."""
    return await skill_call(ctx, "place", {"object": object, "target": target, "relation": relation})


async def push(ctx: Context, object: ObjectName, target: Name) -> Annotated[CallToolResult, SkillResult]:
    """Push an object the hand does not lift (or strike a ball, or push with a held tool) to the target."""
    return await skill_call(ctx, "push", {"object": object, "target": target})


async def insert(ctx: Context, object: ObjectName, target: Name) -> Annotated[CallToolResult, SkillResult]:
    """Insert the held object into the target hole or pose, or fit it (a ring) around the target post."""
    return await skill_call(ctx, "insert", {"object": object, "target": target})


async def upright(ctx: Context, object: ObjectName) -> Annotated[CallToolResult, SkillResult]:
    """Stand a lying object on its end."""
    return await skill_call(ctx, "upright", {"object": object})


async def reach(ctx: Context, target: Name) -> Annotated[CallToolResult, SkillResult]:
    """Bring the hand to the target point and hold it there."""
    return await skill_call(ctx, "reach", {"target": target})


async def wipe(ctx: Context, target: Name) -> Annotated[CallToolResult, SkillResult]:
    """Wipe every marking of the target (geometry.markers) off with the mounted tool."""
    return await skill_call(ctx, "wipe", {"target": target})


def _fixture_skill(skill: str, doc: str) -> Callable[[Context, str], Awaitable[CallToolResult]]:
    """The tool of a fixture skill (open, close, turn_on, turn_off, press): one fixture argument."""

    async def tool(ctx: Context, fixture: Fixture) -> Annotated[CallToolResult, SkillResult]:
        return await skill_call(ctx, skill, {"fixture": fixture})

    tool.__name__ = tool.__qualname__ = skill
    tool.__doc__ = doc
    return tool


open = _fixture_skill(
    "open", "Open a fixture: a drawer or door by its handle into its open range (a latch turned first)."
)
close = _fixture_skill("close", "Close a fixture: every joint of it into its closed range.")
turn_on = _fixture_skill("turn_on", "Turn a fixture on: grip its knob and turn it into its on range.")
turn_off = _fixture_skill("turn_off", "Turn a fixture off: every knob of it into its off range.")
press = _fixture_skill("press", "Press a fixture (a button, a handle) in along its joint to its end.")


SKILLS = tuple(
    Registered(fn, states=True)
    for fn in (pick, place, push, insert, upright, reach, wipe, open, close, turn_on, turn_off, press)
)


def add_skill_table(app: Any) -> None:
    """Serve the skill table (predicate to skill calls) as the resource ``faea://skills/table``."""

    @app.resource(TABLE_URI, name="skill table", description="goal predicate to skill calls", mime_type="text/markdown")
    def skill_table() -> str:
        return table_markdown()
