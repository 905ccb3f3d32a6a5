"""A try: from one `reset` to the next, its control steps, the actions the simulator received, and
the step where the benchmark's success first held."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from faea.adapters.driver import Segment, SegmentResult
from faea.contract.errors import FaeaError
from faea.server.stepping import action_record

OPERATOR_ENDED = "the operator ended this try; call reset to start a new one (get_obs and check_success still work)"


class TryEnded(FaeaError):
    """The operator ended this try (the live view): nothing may move the robot in it any more."""


@dataclass
class Try:
    index: int
    seed: int
    settle_steps: int = 0
    steps: int = 0
    actions: list[dict[str, Any]] = field(default_factory=list)
    success_step: int | None = None
    spoiled: str | None = None  # why the try cannot continue
    opening: dict[str, Any] = field(default_factory=dict)  # reset's result (the skill tier plans from it)
    ended_by_operator: bool = False  # "end this try" on the live view: no step or skill may run in it

    def movable(self) -> Try:
        """This try, for a call that moves the robot (a step, a skill); refused once the operator ended it."""
        if self.ended_by_operator:
            raise TryEnded(OPERATOR_ENDED)
        return self

    @property
    def stopper(self) -> str:
        """Who stopped a step of this try that did not run to its end: the operator, or its client."""
        return "operator" if self.ended_by_operator else "cancel"

    def ran(self, segments: list[Segment], results: list[SegmentResult]) -> bool:
        """Count the segments a step call ran (cancelled or not: every control step counts); True when
        success first held in them."""
        before = self.steps
        for segment, result in zip(segments, results, strict=False):
            self.actions.append(action_record(segment, result.steps))
            if result.success_at is not None and self.success_step is None:
                self.success_step = self.steps + result.success_at
            self.steps += result.steps
        return self.success_step is not None and self.success_step > before
