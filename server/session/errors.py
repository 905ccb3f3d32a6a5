"""The session's refusal: a request it cannot carry out, worded as the model's next move."""

from __future__ import annotations

from faea.contract.errors import FaeaError


class SessionError(FaeaError):
    """A request the session cannot carry out; the message says what to do next."""
