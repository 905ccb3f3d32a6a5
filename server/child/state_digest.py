"""A digest of the simulator's whole state, so that a replay can say it ended where a try ended.

The digest is a SHA-256 over the adapter's `Restorable.sim_state` (the physics: MuJoCo's
positions, velocities and mocap bodies, ManiSkill's state dict) where the adapter has it, else over
the state the tools return. Bits, not rounded numbers: a replay that runs the same control steps
from the same reset ends in the same bits (the simulators here are deterministic on one machine),
so any difference is a different run. ``state_digest_of`` says which state was hashed.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from faea.adapters import driver
from faea.adapters.base import Adapter, Restorable


def state_digest(adapter: Adapter) -> tuple[str, str]:
    """(SHA-256 hex digest, what it hashed: ``sim_state`` or ``state``) of the simulator now."""
    if isinstance(adapter, Restorable):
        value, of = adapter.sim_state(), "sim_state"
    else:
        value, of = driver.observed_state(adapter), "state"
    digest = hashlib.sha256()
    _feed(digest, value)
    return digest.hexdigest(), of


def _feed(digest: Any, value: Any) -> None:
    if isinstance(value, dict):
        for key in sorted(value, key=str):
            digest.update(f"<{key}>".encode())
            _feed(digest, value[key])
        return
    array = np.asarray(value)
    if array.dtype.kind in "biuf":
        numbers = np.ascontiguousarray(array, dtype=np.float64)
        digest.update(f"{numbers.shape}".encode())
        digest.update(numbers.tobytes())
    else:  # names and other plain values
        digest.update(json.dumps(value, sort_keys=True, default=str).encode())
