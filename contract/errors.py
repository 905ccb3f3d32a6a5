"""The one root of every error faea means a person or a model to read.

Each message says what was wrong, what is valid and what to do next; `faea` prints it and exits 2,
and the server turns it into a tool error. Anything else that escapes is a bug.
"""

from __future__ import annotations


class FaeaError(Exception):
    """Base class of faea's user-facing errors."""


class UnknownNameError(FaeaError, LookupError):
    """A name (benchmark, task, prompt variant, ...) that is not registered; the message lists the valid ones."""


class UnavailableError(FaeaError):
    """Something registered that cannot run here (not installed, no device, missing assets)."""


class SimulatorError(FaeaError):
    """The simulator could not carry out a request (unstable physics, a bad internal state).

    The worker reports it to the server as a tool error; the try must be reset afterwards.
    """
