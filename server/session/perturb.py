"""Perturbed observations: what a perception stack would hand the agent instead of exact poses.

A `Perturbation` is set on ``faea serve`` (and ``run``/``batch``) with ``--perturb``: a named
profile (`PROFILES`), ``key=value`` pairs, or both (``medium,drop=0.2``). It applies to every state
a tool returns (reset, get_obs, step), to the *objects* (`faea.server.observation.object_of`):

* ``noise`` (m): Gaussian noise, σ per axis, on each object position, drawn per observation;
* ``rot`` (°): a random rotation with σ per axis (a rotation vector) applied to each object rotation;
  ``yaw`` (°): Gaussian noise about the vertical only;
* ``bias`` (m): one offset of this length, in a direction drawn once per try, added to every object position;
* ``latency`` (control steps): objects are seen as they were k steps ago (the worker keeps the
  states of the last k steps);
* ``drop`` (probability): each object is missing from an observation (its ``_pos`` and ``_rpy``).

Never perturbed: proprioception (``hand_*``, the gripper: encoders do not need a camera), the
structured goal (``goal_pos``), joint positions (``*_qpos``), the reset's scene geometry, success,
the episode the session records (the clipped commanded targets) and replay. Every draw comes from
one generator per try, seeded by ``(seed, try)``: the same seed and calls give the same
observations. The seed defaults to the server's ``--seed``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from faea.adapters.base import STATE_DECIMALS
from faea.contract.errors import FaeaError
from faea.contract.rotations import axis_angle_matrix, rpy, rpy_to_matrix
from faea.server.observation import is_goal, is_proprioception, object_of

UNITS = {"noise": "m", "rot": "deg", "yaw": "deg", "bias": "m", "latency": "control steps", "drop": "probability"}
MAX_LATENCY = 50  # control steps the worker may keep


class PerturbationError(FaeaError):
    """A --perturb value that cannot be used; the message says the valid form."""


@dataclass(frozen=True)
class Perturbation:
    noise: float = 0.0
    rot: float = 0.0
    yaw: float = 0.0
    bias: float = 0.0
    latency: int = 0
    drop: float = 0.0
    seed: int | None = None  # None: the server's episode seed

    def __post_init__(self) -> None:
        for name in ("noise", "rot", "yaw", "bias", "drop"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise PerturbationError(f"perturbation {name}={value} must be a number >= 0 ({UNITS[name]})")
        if self.drop > 1:
            raise PerturbationError(f"perturbation drop={self.drop} is a probability: give 0..1")
        if not 0 <= self.latency <= MAX_LATENCY:
            raise PerturbationError(f"perturbation latency={self.latency} must be 0..{MAX_LATENCY} control steps")

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) for f in fields(self) if f.name != "seed")

    def describe(self) -> dict[str, Any]:
        """The non-zero settings (and the seed when one is set), for meta.json and labels."""
        return {k: v for k, v in asdict(self).items() if v not in (0, 0.0, None)}

    def label(self) -> str:
        """``noise=0.01,latency=2`` (``none`` when nothing is perturbed): a --perturb value and a folder name."""
        return ",".join(f"{k}={v:g}" for k, v in self.describe().items()) or "none"


PROFILES: dict[str, Perturbation] = {
    "none": Perturbation(),
    "low": Perturbation(noise=0.005, yaw=2.0),
    "medium": Perturbation(noise=0.01, yaw=5.0, bias=0.01, latency=2, drop=0.05),
    "high": Perturbation(noise=0.02, yaw=10.0, bias=0.02, latency=4, drop=0.15),
}


def _value(key: str, raw: str, text: str) -> float | int:
    try:
        return int(raw) if key in ("latency", "seed") else float(raw)
    except ValueError:
        kind = "a whole number" if key in ("latency", "seed") else "a number"
        raise PerturbationError(f"--perturb {text!r}: {key}={raw!r} is not {kind}") from None


def parse_grid(text: str) -> list[Perturbation]:
    """Every point of ``noise=0/0.01/0.02,latency=0/2``: values separated by ``/`` span a grid."""
    base: dict[str, Any] = {}
    axes: list[tuple[str, list[str]]] = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        if part in PROFILES:
            base.update(PROFILES[part].describe())
            continue
        key, sep, raw = part.partition("=")
        if not sep or key not in (*UNITS, "seed"):
            raise PerturbationError(
                f"--perturb {text!r}: {part!r} is neither a profile ({', '.join(PROFILES)}) nor key=value with a key "
                f"of {', '.join(f'{k} ({u})' for k, u in UNITS.items())}, seed; e.g. --perturb noise=0.01,yaw=5"
            )
        axes = [(k, v) for k, v in axes if k != key]
        base.pop(key, None)
        axes.append((key, raw.split("/")))
    points = [dict(base)]
    for key, raws in axes:
        points = [{**point, key: _value(key, raw, text)} for point in points for raw in raws]
    return [Perturbation(**point) for point in points]


def parse_perturbation(text: str) -> Perturbation:
    """One perturbation (a profile and/or key=value pairs); a grid is refused here."""
    points = parse_grid(text)
    if len(points) != 1:
        raise PerturbationError(
            f"--perturb {text!r} is a grid of {len(points)} settings; a grid ('/' between values) is for faea batch"
        )
    return points[0]


class Perturber:
    """The perturbation of one session: a generator per try, applied to each state returned."""

    def __init__(self, spec: Perturbation, seed: int) -> None:
        self.spec = spec
        self.seed = spec.seed if spec.seed is not None else seed
        self._rng = np.random.default_rng([self.seed, 0])
        self._bias = np.zeros(3)
        self.try_index = 0

    def start_try(self, try_index: int) -> None:
        """A fresh generator for try `try_index`, and its bias (a fixed length, a random direction)."""
        self.try_index = try_index
        self._rng = np.random.default_rng([self.seed, try_index])
        direction = self._rng.normal(size=3)
        self._bias = self.spec.bias * direction / max(float(np.linalg.norm(direction)), 1e-12)

    def apply(self, state: dict[str, Any], delayed: dict[str, Any] | None = None) -> dict[str, Any]:
        """`state` as the agent sees it; `delayed` is the state `latency` steps ago (None: no history)."""
        spec = self.spec
        seen = dict(state) if not (spec.latency and delayed is not None) else _delayed(state, delayed)
        objects = list(dict.fromkeys(name for name in map(object_of, seen) if name is not None))
        for name in objects:
            # A fixed number of draws per object and observation, whatever is present or dropped.
            missing = self._rng.random() < spec.drop
            offset = self._rng.normal(scale=spec.noise, size=3) if spec.noise else np.zeros(3)
            turn = self._rng.normal(scale=spec.rot, size=3) if spec.rot else np.zeros(3)
            yaw = self._rng.normal(scale=spec.yaw) if spec.yaw else 0.0
            if missing:
                seen.pop(f"{name}_pos", None)
                seen.pop(f"{name}_rpy", None)
                continue
            position = seen.get(f"{name}_pos")
            if isinstance(position, list) and len(position) == 3:
                moved = np.asarray(position, dtype=np.float64) + self._bias + offset
                seen[f"{name}_pos"] = (np.round(moved, STATE_DECIMALS) + 0.0).tolist()
            rotation = seen.get(f"{name}_rpy")
            if isinstance(rotation, list) and len(rotation) == 3 and (spec.rot or spec.yaw):
                # World-frame noise: a yaw about the vertical after a small random rotation.
                noise = axis_angle_matrix(np.radians([0.0, 0.0, yaw])) @ axis_angle_matrix(np.radians(turn))
                seen[f"{name}_rpy"] = rpy(noise @ rpy_to_matrix(rotation))
        return seen


def _delayed(state: dict[str, Any], delayed: dict[str, Any]) -> dict[str, Any]:
    """The hand, gripper and goal from now; everything perceived (objects, joints, `moving`) from then."""
    now = {k for k in state if is_proprioception(k) or is_goal(k)}
    seen = {k: (v if k in now else delayed[k]) for k, v in state.items() if k in now or k in delayed}
    seen.update({k: v for k, v in delayed.items() if k not in seen and not is_proprioception(k)})
    return seen
