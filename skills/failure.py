"""A skill's failure: a typed reason (`faea.contract.skills.FailureReason`) and what it saw.

Reflection (`faea.skills.lessons`) reads the reason and the object or joint it names; the words
(`detail`) are for people and models. `str(failure)` is the detail, so a failure reads as before.
"""

from __future__ import annotations

from dataclasses import dataclass

from faea.contract.skills import NEXT_MOVES, FailureReason


@dataclass(frozen=True)
class Failure:
    reason: FailureReason
    detail: str
    subject: str = ""  # the object or joint the failure is about, where there is one

    def __str__(self) -> str:
        return self.detail

    @property
    def next(self) -> str:
        """What to try next (the contract's advice for the reason)."""
        return NEXT_MOVES[self.reason]
