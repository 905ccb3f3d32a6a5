"""A try: from one `reset` to the next, its control steps, the actions the simulator received, the
step where the benchmark's success first held, and the simulator's state after its last call."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from faea.adapters.driver import Segment, SegmentResult
from faea.contract.errors import FaeaError
from faea.contract.results import ResetResult
from faea.server.session.stepping import action_record
from faea.server.session.try_file import EncodedActions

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
    opening: ResetResult | None = None  # reset's result (the skill tier plans from it)
    ended_by_operator: bool = False  # "end this try" on the live view: no step or skill may run in it
    # After the try's last call that returned: the digest of the simulator's whole state
    # (`faea.server.child.state_digest`), what it hashed, the state as the simulator gave it (unperturbed),
    # and whether the benchmark's success held then.
    state_digest: str = ""
    state_digest_of: str = "sim_state"
    final_state: dict[str, Any] = field(default_factory=dict)
    final_success: bool = False
    ended_by: str | None = None  # what ended it ("reset", "the session's end", ...); None while it runs
    encoded: EncodedActions = field(default_factory=EncodedActions)  # `actions` as its episode file holds them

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
            action = action_record(segment, result.steps)
            if result.cancelled:
                action["cancelled"] = (
                    True  # its client cancelled the call, the operator ended the try, or the step timeout stopped it
                )
            self.actions.append(action)
            if result.success_at is not None and self.success_step is None:
                self.success_step = self.steps + result.success_at
            self.steps += result.steps
        self.encoded.extend(self.actions)
        return self.success_step is not None and self.success_step > before

    def reached(self, digest: str, state: dict[str, Any], success: bool) -> None:
        """The simulator after a call of this try: what its episode says the try ended in, so far."""
        self.state_digest, self.final_state, self.final_success = digest, state, success

    @property
    def outcome(self) -> str:
        """`faea.server.session.episode.OUTCOMES`: success once it held, else how the try stands."""
        if self.success_step is not None:
            return "success"
        if self.spoiled:
            return "spoiled"
        return "running" if self.ended_by is None else "failed"

    def record(self) -> dict[str, Any]:
        """What the try's episode (`faea.server.session.episode.try_record`) is made of."""
        return {
            "try": self.index,
            "seed": self.seed,
            "outcome": self.outcome,
            "ended_by": self.spoiled or self.ended_by,
            "success_step": self.success_step,
            "final_success": self.final_success,
            "settle_steps": self.settle_steps,
            "actions": list(self.actions),
            "state_digest": self.state_digest,
            "state_digest_of": self.state_digest_of,
            "final_state": self.final_state,
        }
