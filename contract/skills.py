"""The skill tier's contract: why a skill failed (`FailureReason`) and what a skill tool returns
(`SkillResult`). The skill library (`faea.skills`) reports its failures with these reasons; the
server's skill tools (`faea serve --tools skills`) return them to the model."""

from __future__ import annotations

from enum import Enum
from typing import Literal

from pydantic import Field

from faea.contract.results import CancelledCall, SegmentSummary, State, _Result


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
    arguments: dict[str, str] = Field(description="its arguments")
    outcome: Literal["done", "failed"] = Field(
        description="done: the skill ran to its end (check_success is the judge of the task); failed: it gave up"
    )
    reason: FailureReason | None = Field(None, description="why it failed (a fixed set of reasons)")
    detail: str | None = Field(None, description="what it saw when it failed, in words")
    next: str | None = Field(None, description="what to try next, when it failed")
    step_calls: int = Field(description="primitive step calls the skill made (each logged inside this call)")
    steps: int = Field(description="control steps this call ran")
    segments: list[SegmentSummary] = Field(description="each motion segment the skill's step calls ran, in order")
    success: bool = Field(description="the benchmark's success after the last step")
    t: int = Field(description="control steps of this try so far")
    steps_left: int = Field(description="control steps left in this try's episode limit")
    state: State = Field(description="the state after the skill")
    cancelled_calls: list[CancelledCall] | None = Field(None, description="calls the client cancelled since")
    operator_notes: list[str] | None = Field(
        None, description="notes from the person watching (the live view): read them, they steer this run"
    )
