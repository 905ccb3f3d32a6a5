"""The skill tier's contract: the skill table (which skill calls bring each goal predicate about), why a
skill failed (`FailureReason`) and what a skill tool returns (`SkillResult`).

The skill library (`faea.skills`) reports its failures with these reasons; the server's skill tools
(`faea serve --tools skills`) return them to the model, and serve the table as a resource
(``faea://skills/table``); docs/skills.md shows it (`table_markdown`, checked by a test).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Literal

from pydantic import Field

from faea.contract.goals import SIGNATURES, Predicate, PredicateName
from faea.contract.results import CancelledCall, State, _Result

P = PredicateName
# The predicate's name in lower case; "aside": down on the table out of the target's way (a plan's own call).
Relation = Literal["on", "in", "at", "beside", "above", "aside"]
PLACEMENTS: tuple[PredicateName, ...] = (P.ON, P.IN, P.AT, P.BESIDE, P.ABOVE)  # pick, then place with a relation
FIXTURE_SKILLS: dict[PredicateName, str] = {
    P.OPEN: "open",
    P.CLOSE: "close",
    P.TURN_ON: "turn_on",
    P.TURN_OFF: "turn_off",
    P.PRESS: "press",
}
SKILLS: tuple[str, ...] = (
    "pick", "place", "push", "insert", "upright", *FIXTURE_SKILLS.values(), "reach", "wipe",
)  # fmt: skip


@dataclass(frozen=True)
class SkillCall:
    """One skill tool call: the tool and its arguments (names as the goal's predicate gives them)."""

    tool: str
    arguments: dict[str, str | list[str]]


def snake_case(name: str) -> str:
    """``TurnOn`` -> ``turn_on``: the skill a predicate without a row of its own maps to."""
    return "".join(f"_{c.lower()}" if c.isupper() and i else c.lower() for i, c in enumerate(name))


def skill_calls(predicate: Predicate, graspable: bool = True, reachable: bool = True) -> list[SkillCall]:
    """The skill table: the calls that bring `predicate` about. `graspable`: whether reset's geometry lets
    the gripper take its object (not ``graspable: false``); `reachable`: whether the hand reaches its
    target (not ``reachable: false``); either false turns a placement into one push.

    - On, In, At, Beside, Above(o, t): pick(o), then place(o, t, relation = the predicate's name in
      lower case); push(o, t) where o is not graspable or t not reachable;
    - Inserted(o, t): pick(o), then insert(o, t);
    - Lift(o), Holding(o): pick(o) (it lifts the object clear and keeps it in the hand);
    - Open, Close, TurnOn, TurnOff, Press(f): the fixture skill open, close, turn_on, turn_off, press(f);
    - HandAt(t): reach(t);
    - any other predicate P(args): the skill named P in snake case, with the same arguments
      (Upright(o): upright(o); Wipe(t): wipe(t)).
    """
    args = predicate.arguments()
    name = predicate.name
    if name in PLACEMENTS:
        if not graspable or not reachable:
            return [SkillCall("push", {"object": args["object"], "target": args["target"]})]
        relation = name.value.lower()
        return [SkillCall("pick", {"object": args["object"]}),
                SkillCall("place", {"object": args["object"], "target": args["target"], "relation": relation})]  # fmt: skip
    if name is P.INSERTED:
        return [SkillCall("pick", {"object": args["object"]}), SkillCall("insert", dict(args))]
    if name in (P.LIFT, P.HOLDING):
        return [SkillCall("pick", {"object": args["object"]})]
    if name in FIXTURE_SKILLS:
        return [SkillCall(FIXTURE_SKILLS[name], dict(args))]
    if name is P.HAND_AT:
        return [SkillCall("reach", dict(args))]
    return [SkillCall(snake_case(name.value), dict(args))]


def _shown(call: SkillCall, placeholders: set[str]) -> str:
    """A call as the table writes it: the predicate's arguments by their letters, the rest by name."""
    parts = [str(v) if v in placeholders else f'{k}="{v}"' for k, v in call.arguments.items()]
    return f"{call.tool}({', '.join(parts)})"


def _row(name: PredicateName) -> str:
    letters = {"object": "o", "target": "t", "fixture": "f"}
    example = Predicate.of(name, *(letters[role] for role in SIGNATURES[name]))
    placeholders = set(letters.values())
    calls = ", then ".join(_shown(c, placeholders) for c in skill_calls(example))
    if name in PLACEMENTS:
        calls += "; where o is not graspable or t not reachable: " + _shown(
            skill_calls(example, graspable=False)[0], placeholders
        )
    return f"| {example} | {calls} |"


def table_markdown() -> str:
    """The skill table as docs/skills.md and the ``faea://skills/table`` resource show it."""
    lines = ["| predicate | skill calls |", "| --- | --- |", *(_row(name) for name in PredicateName)]
    return "\n".join(lines) + "\n"


class FailureReason(str, Enum):
    """Why a skill gave up: one reason each, with what to try next (`NEXT_MOVES`)."""

    GRASP_MISSED = "grasp_missed"  # the fingers closed on air, or the object did not rise with the hand
    NOT_HELD = "not_held"  # a carry or place began, or went on, without the object in the hand
    OFF_TARGET = "off_target"  # the object was let go, or pushed, but its goal does not hold
    JOINT_SHORT = "joint_short"  # a drawer, door or knob stopped short of the range it was moved toward
    BLOCKED = "blocked"  # the hand stalled against something, or could not get where the motion needs it
    UNREACHABLE = "unreachable"  # the point the skill needs lies outside the arm's reach or workspace
    EPISODE_LIMIT = "episode_limit"  # the try's control steps ran out
    UNKNOWN_NAME = "unknown_name"  # no object, region or fixture of that name in this scene
    NO_SUCH_FIXTURE = "no_such_fixture"  # the fixture has no joint that moves that way (or the scene none)
    STOPPED = "stopped"  # the call was cancelled or timed out (its steps count)
    TRY_ENDED = "try_ended"  # the operator ended the try (the live view): nothing moves in it any more


NEXT_MOVES: dict[FailureReason, str] = {
    FailureReason.GRASP_MISSED: "call pick again (it tries the next grasp), or step to adjust the hand by hand",
    FailureReason.NOT_HELD: "call pick(object) first, then this skill",
    FailureReason.OFF_TARGET: "pick the object again and place it, or nudge it with step; check_success tells",
    FailureReason.JOINT_SHORT: "call the skill again (it comes at the handle another way), or step along the joint",
    FailureReason.BLOCKED: "clear the way (move what blocks it) or approach from another side with step",
    FailureReason.UNREACHABLE: "choose another target, or move the object nearer the robot first",
    FailureReason.EPISODE_LIMIT: "call check_success, then reset for a new try",
    FailureReason.UNKNOWN_NAME: "use a name that reset's geometry lists (objects, regions, joints)",
    FailureReason.NO_SUCH_FIXTURE: "use a fixture whose joint reset's geometry lists with that range",
    FailureReason.STOPPED: "get_obs to see where things are, then call the skill again",
    FailureReason.TRY_ENDED: "call reset to start a new try (the operator ended this one)",
}


class SkillResult(_Result):
    """What a skill tool returns: its outcome, the control steps it ran, and the state after them."""

    skill: str = Field(description="the skill that ran")
    arguments: dict[str, str | list[str]] = Field(description="its arguments")
    outcome: Literal["done", "failed"] = Field(
        description="done: the skill ran to its end (check_success is the judge of the task); failed: it gave up"
    )
    reason: FailureReason | None = Field(None, description="why it failed (a fixed set of reasons)")
    detail: str | None = Field(None, description="what it saw when it failed, in words")
    subject: str | None = Field(None, description="the object or joint the failure is about")
    next: str | None = Field(None, description="what to try next, when it failed")
    step_calls: int = Field(description="primitive step calls the skill made (each logged inside this call)")
    steps: int = Field(description="control steps this call ran")
    stalled: int | None = Field(None, description="segments that stalled (the hand blocked on the way), when any did")
    success: bool = Field(description="the benchmark's success after the last step")
    t: int = Field(description="control steps of this try so far")
    steps_left: int = Field(description="control steps left in this try's episode limit")
    state: State = Field(description="the state after the skill")
    cancelled_calls: list[CancelledCall] | None = Field(None, description="calls the client cancelled since")
    operator_notes: list[str] | None = Field(
        None, description="notes from the person watching (the live view): read them, they steer this run"
    )


if __name__ == "__main__":
    print(table_markdown(), end="")
