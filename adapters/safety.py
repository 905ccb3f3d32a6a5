"""The safety supervisor: limits checked at every control step, independently of the agent.

It watches what a real cell's supervisor would: the end-effector's speed (from consecutive hand
positions and the control rate), the net contact force any one body exerts on the robot's links
(MuJoCo contact forces; SAPIEN contact impulses over the time step), and the force of contacts
with the table or fixtures (bodies welded to the world). `faea.adapters.driver.run_segment`
consults it after every control step; a step that breaks a limit ends the segment at once, and
the segment's result carries the violation. With no limits set nothing is computed.

Speed works on every adapter; force and collision need `faea.adapters.sensing.ContactSensing`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from faea.adapters.base import Adapter
from faea.adapters.sensing import contact_sensing
from faea.contract.errors import FaeaError

UNITS = {"speed": "m/s", "force": "N", "collision": "N"}
WHAT = {
    "speed": "end-effector speed",
    "force": "net contact force of one body on the robot",
    "collision": "contact force of the table or a fixture on the robot",
}


class SafetyLimitError(FaeaError):
    """A --safety value that cannot be used; the message gives the valid form."""


@dataclass(frozen=True)
class SafetyLimits:
    """Limits in SI units; None leaves a quantity unchecked."""

    speed: float | None = None  # m/s, the end effector
    force: float | None = None  # N, net force of any one body (object or fixture) on the robot
    collision: float | None = None  # N, the same for static bodies only: the table, walls, fixtures

    def __post_init__(self) -> None:
        for name, value in self.items():
            if not (math.isfinite(value) and value > 0):
                raise SafetyLimitError(f"safety limit {name}={value} must be a number greater than 0 ({UNITS[name]})")

    def items(self) -> list[tuple[str, float]]:
        return [(f.name, getattr(self, f.name)) for f in fields(self) if getattr(self, f.name) is not None]

    @property
    def active(self) -> bool:
        return bool(self.items())

    @property
    def needs_contacts(self) -> bool:
        return self.force is not None or self.collision is not None

    def describe(self) -> dict[str, float]:
        return {k: v for k, v in asdict(self).items() if v is not None}

    def label(self) -> str:
        """``speed=1,force=80``: the --safety value that gives these limits (``off`` for none)."""
        return ",".join(f"{k}={v:g}" for k, v in self.describe().items()) or "off"


# `--safety on`: above every peak of the scripted agents on LIBERO, robosuite and ManiSkill
# (bench/safety_peaks.py: 0.99 m/s, 161 N, 46 N). MetaWorld's mocap hand presses far harder in its
# own experts' runs (up to 4.6 kN); docs/robustness.md gives its peaks to choose limits from.
DEFAULT_LIMITS = SafetyLimits(speed=2.0, force=250.0, collision=100.0)


@dataclass(frozen=True)
class SafetyViolation:
    """The first step of a segment that broke a limit."""

    limit: str  # "speed" | "force" | "collision"
    value: float  # what was measured (m/s or N)
    threshold: float  # the limit it broke
    step: int  # 1-based control step within the segment
    body: str | None = None  # the body whose contact broke a force or collision limit

    def describe(self) -> dict[str, Any]:
        described: dict[str, Any] = {
            "limit": self.limit,
            "value": round(self.value, 3),
            "max": self.threshold,
            "unit": UNITS[self.limit],
        }
        if self.body:
            described["body"] = self.body
        return described

    def sentence(self) -> str:
        where = f" ({self.body})" if self.body else ""
        return (
            f"{WHAT[self.limit]} {self.value:.3g} {UNITS[self.limit]}{where} broke the limit of "
            f"{self.threshold:g} {UNITS[self.limit]}"
        )


@dataclass
class Supervisor:
    """Checks one adapter's control steps against `limits`; keeps the peaks it saw.

    A motion that starts pressing harder than a limit (the hand still on the table after a stop)
    may back off but not press harder: for the `step` call the supervisor watches, the force measured
    when it started is the limit, if that is higher. (Contact forces chatter from step to step: a
    limit that followed them down would stop the retreat itself.)
    """

    adapter: Adapter
    limits: SafetyLimits
    benchmark: str = ""
    peaks: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.limits.needs_contacts:
            contact_sensing(self.adapter, self.benchmark or "this simulator")
        self._hz = float(self.adapter.action_spec.control_hz)
        self._previous = np.asarray(self.adapter.hand_position(), dtype=np.float64)
        self._allowed = dict(self.limits.items())
        for name, value, _ in self._contact_values():
            self._allowed[name] = max(self._allowed[name], value)

    def _contact_values(self) -> list[tuple[str, float, str | None]]:
        """(limit, newtons, body) of the strongest contact and of the strongest static one, as limited."""
        limits = self.limits
        if not limits.needs_contacts:
            return []
        contacts = self.adapter.robot_contact_forces()  # type: ignore[attr-defined]
        values = []
        if limits.force is not None:
            strongest = max(contacts, key=lambda c: c.force, default=None)
            values.append(("force", strongest.force if strongest else 0.0, strongest.body if strongest else None))
        if limits.collision is not None:
            fixed = max((c for c in contacts if c.static), key=lambda c: c.force, default=None)
            values.append(("collision", fixed.force if fixed else 0.0, fixed.body if fixed else None))
        return values

    def check(self, step: int) -> SafetyViolation | None:
        """After control step `step` of a segment: the first limit broken, if any."""
        hand = np.asarray(self.adapter.hand_position(), dtype=np.float64)
        measured = self._contact_values()
        if self.limits.speed is not None:
            measured.insert(0, ("speed", float(np.linalg.norm(hand - self._previous)) * self._hz, None))
        self._previous = hand
        violation = None
        for name, value, body in measured:
            self.peaks[name] = max(self.peaks.get(name, 0.0), value)
            threshold = getattr(self.limits, name)
            if violation is None and value > self._allowed[name]:
                violation = SafetyViolation(name, value, threshold, step, body)
        return violation


def parse_limits(text: str) -> SafetyLimits:
    """``on`` (the defaults), ``off``, or ``speed=1.0,force=80,collision=30`` (``on,force=80`` overrides)."""
    values: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",") if p.strip()):
        if part in ("on", "default", "defaults"):
            values = {**DEFAULT_LIMITS.describe(), **values}
            continue
        if part == "off":
            continue
        key, sep, raw = part.partition("=")
        if not sep or key not in UNITS:
            raise SafetyLimitError(
                f"--safety {text!r}: {part!r} is not a limit; give 'on' (speed={DEFAULT_LIMITS.speed}, "
                f"force={DEFAULT_LIMITS.force}, collision={DEFAULT_LIMITS.collision}) and/or key=value with keys "
                f"{', '.join(f'{k} ({u})' for k, u in UNITS.items())}, e.g. --safety speed=1.0,force=80"
            )
        try:
            values[key] = float(raw)
        except ValueError:
            raise SafetyLimitError(f"--safety {text!r}: {raw!r} is not a number for {key}") from None
    return SafetyLimits(**values)
