"""The skill tier (`faea serve --tools skills`): skill tools beside the five primitives.

Each skill tool runs a skill of the library (`faea.skills.tier`) in-process, as primitive `step`
calls on the caller's own session (`SessionTools`): one logged call whose result lists its
segments, its control steps counted in the try's limit and recorded in the episode (so replay
re-runs them), the task judged by the benchmark as after any step. It returns a typed outcome
(`faea.contract.skills.SkillResult`): done, or failed with a reason and what to try next.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from mcp.server.mcpserver import Context
from mcp_types import CallToolResult
from pydantic import Field

from faea.contract.segment import Segment
from faea.contract.skills import SkillResult
from faea.server.mcp.results import typed
from faea.server.mcp.tool_calls import run_call
from faea.server.mcp.tools import Registered
from faea.server.session.session import SessionError, SimSession
from faea.skills.tier import Memory, call_skill

NOTICES = ("cancelled_calls", "operator_notes")  # what a result tells once: gathered for the skill's result

ObjectName = Annotated[
    str, Field(min_length=1, max_length=200, description="a movable object, as reset's geometry names it")
]
Target = Annotated[
    str, Field(min_length=1, max_length=200, description="a goal region or an object, as reset's geometry names it")
]
Fixture = Annotated[
    str,
    Field(
        min_length=1,
        max_length=200,
        description="an articulated fixture (a cabinet, a drawer's region, a stove), as reset's geometry and goal name it",
    ),
]


class SessionTools:
    """`faea.skills.tools.Tools` over a session, in-process: the skill's step calls are the session's own
    steps, inside the skill tool's call. What a result tells once (cancelled calls, operator notes) is
    gathered here for the skill's own result."""

    def __init__(self, session: SimSession) -> None:
        self.session = session
        self.notices: dict[str, list[Any]] = {}
        self.steps = 0  # control steps the skill's step calls ran so far

    def _told(self, result: dict[str, Any]) -> dict[str, Any]:
        for key in NOTICES:
            if key in result:
                self.notices.setdefault(key, []).extend(result.pop(key))
        return result

    async def reset(self, seed: int | None = None) -> dict[str, Any]:
        raise SessionError("a skill does not reset the try: call reset yourself")

    async def get_obs(self) -> dict[str, Any]:
        observation, _ = await self.session.get_obs(None, 16, 16)
        return self._told(observation)

    async def step(self, arguments: dict[str, Any]) -> dict[str, Any]:
        if self.session.call.interrupted:  # cancelled between two of the skill's steps: run no more
            raise SessionError("the skill was cancelled by its client")
        waypoints = arguments.pop("waypoints", None) or []
        requests = [Segment(**arguments), *(Segment(**w) for w in waypoints)]
        result = self._told(await self.session.step(requests))
        self.steps += result["steps"]
        # What the skill call did so far, for its notice if its client cancels it (not one step's share).
        self.session.call.summary = {"steps_run": self.steps, "t": result["t"]}
        return result

    async def check_success(self) -> dict[str, Any]:
        return self._told(await self.session.check_success())


async def play(session: SimSession, skill: str, arguments: dict[str, str]) -> dict[str, Any]:
    """One skill call on the session's running try: the `SkillResult` payload."""
    current = session.current_try().movable()
    if session.skill_memory is None:
        session.skill_memory = Memory()
    tools = SessionTools(session)
    payload = await call_skill(tools, current.opening, skill, dict(arguments), session.skill_memory)
    return {**payload, **tools.notices}


async def skill_call(ctx: Context, skill: str, arguments: dict[str, str]) -> CallToolResult:
    """One skill tool's call: the skill run on the caller's session, its `SkillResult`."""

    async def body(session: SimSession) -> CallToolResult:
        return typed(SkillResult, await play(session, skill, arguments))

    return await run_call(ctx, skill, arguments, body)


async def pick(ctx: Context, object: ObjectName) -> Annotated[CallToolResult, SkillResult]:
    """Grasp a movable object and lift it clear of everything around it.

    Plans a grasp from the object's size and pose (across its narrow side when it fits between the
    fingers, else on its rim), approaches from above, closes and lifts; tries up to 3 grasps, and a
    further call starts from the next one. Runs as step calls in this try (they count in its
    control steps). Returns `outcome` done, or failed with `reason`, `detail` and `next`, and the state.
    """
    return await skill_call(ctx, "pick", {"object": object})


async def place(
    ctx: Context,
    object: ObjectName,
    target: Target,
    relation: Annotated[
        Literal["on", "in"], Field(description="on: rest on the target's top; in: inside a region's box")
    ] = "on",
) -> Annotated[CallToolResult, SkillResult]:
    """Carry the object held in the hand to a target and let it go there (call pick first).

    The object's origin goes over the target (a region's centre, an object's top), lined up with a
    long region, and is released just above where it rests; the hand then rises. A region inside a
    closed drawer or cabinet fails with reason `blocked`: open it first. Check the task with
    check_success. Returns `outcome` done, or failed with `reason`, `detail` and `next`, and the state.
    """
    return await skill_call(ctx, "place", {"object": object, "target": target, "relation": relation})


async def push(ctx: Context, object: ObjectName, target: Target) -> Annotated[CallToolResult, SkillResult]:
    """Slide an object along the table until it is on the target, pushing it with the closed fingers.

    For what is too wide or flat to lift. Returns `outcome` done, or failed with `reason`, `detail`
    and `next`, and the state.
    """
    return await skill_call(ctx, "push", {"object": object, "target": target})


_NO_FIXTURE = (
    " Where the scene has no such fixture, it fails with reason `no_such_fixture` and lists the fixtures"
    " there are. Returns `outcome` done, or failed with `reason`, `detail` and `next`, and the state."
)


async def open(ctx: Context, fixture: Fixture) -> Annotated[CallToolResult, SkillResult]:
    return await skill_call(ctx, "open", {"fixture": fixture})


async def close(ctx: Context, fixture: Fixture) -> Annotated[CallToolResult, SkillResult]:
    return await skill_call(ctx, "close", {"fixture": fixture})


async def turn_on(ctx: Context, fixture: Fixture) -> Annotated[CallToolResult, SkillResult]:
    return await skill_call(ctx, "turn_on", {"fixture": fixture})


async def turn_off(ctx: Context, fixture: Fixture) -> Annotated[CallToolResult, SkillResult]:
    return await skill_call(ctx, "turn_off", {"fixture": fixture})


# The fixture skills share their last sentences: their docstrings are put together once.
open.__doc__ = (
    "Open an articulated fixture: pull a drawer or a door by its handle until it is in its open range." + _NO_FIXTURE
)
close.__doc__ = "Close an articulated fixture: push a drawer or door into its closed range (every joint)." + _NO_FIXTURE
turn_on.__doc__ = "Turn a fixture on: grip its knob and turn it into its on range (a stove)." + _NO_FIXTURE
turn_off.__doc__ = "Turn a fixture off: turn every knob of it into its off range." + _NO_FIXTURE

SKILLS = tuple(Registered(fn, states=True) for fn in (pick, place, push, open, close, turn_on, turn_off))
