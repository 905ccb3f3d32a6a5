"""A generic fake model for the real Claude Code CLI offline: it knows no task, only what the tools return.

It reads `reset`'s structured goal and plays it, either over the skill tier (`GoalModel("skills")`: the
skill calls `faea.skills.plan.plan` derives from the goal, one tool call each) or over the
five primitives (`GoalModel("primitives")`: the library's goal plan, `GoalStrategy`, as one `step` call
per move). Then `check_success`; solved: done; not: reset and play again, up to `tries`. It counts the
characters of every request body (what a model would read: each request resends the conversation).
"""

from __future__ import annotations

import json
from typing import Any

from faea.contract import ResetResult
from faea.skills import TryReport, step_arguments
from faea.skills.goals import GoalStrategy
from faea.skills.plan import plan
from faea.skills.world import Observed, World
from tests.launcher.fake_anthropic import ScriptedModel

DONE = [{"type": "text", "text": "The task is solved."}], "end_turn"


class GoalModel(ScriptedModel):
    def __init__(self, tier: str, tries: int = 3) -> None:
        super().__init__("fake", "pick-place")  # the base's strategy is unused: the plan comes from the goal
        self.tier, self.tries = tier, tries
        self.request_chars = 0
        self.largest_result = 0  # the longest tool result it was sent (characters)
        self.resets = 0
        self._pending: list[tuple[str, dict[str, Any]]] = []
        self._plan: GoalStrategy | None = None

    def reply(self, body: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        self.request_chars += len(json.dumps(body))
        self.requests.append(body)
        tool, result, is_error = self._last_tool_result(body["messages"])
        self.largest_result = max(self.largest_result, len(result))
        if tool is None:
            return self._reset()
        payload = json.loads(result) if not is_error else {}
        if tool == "check_success":
            if payload.get("success"):
                return DONE
            return (
                self._reset() if self.resets < self.tries else ([{"type": "text", "text": "Out of tries."}], "end_turn")
            )
        if tool == "reset":
            self._start(payload)
        elif is_error or payload.get("success") or payload.get("outcome") == "failed":
            return self._use("check_success", {})
        return self._next(payload)

    def _reset(self) -> tuple[list[dict[str, Any]], str]:
        self.resets += 1
        return self._use("reset", {})

    def _start(self, payload: dict[str, Any]) -> None:
        opening = ResetResult.model_validate(payload)
        if self.tier == "skills":
            self._pending = [(c.call.tool, dict(c.call.arguments)) for c in plan(World(opening))]
        else:
            previous = None if self._plan is None else TryReport(self.resets - 1, False, 0, {})
            self._plan = self._plan or GoalStrategy("")
            self._plan.start(opening, self.resets, previous)

    def _next(self, payload: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        if self.tier == "skills":
            if not self._pending:
                return self._use("check_success", {})
            tool, arguments = self._pending.pop(0)
            return self._use(tool, arguments)
        assert self._plan is not None
        move = self._plan.next_move(Observed(payload["state"]))
        return self._use("check_success", {}) if move is None else self._use("step", step_arguments(move))
