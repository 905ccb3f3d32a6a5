"""Made-up episodes (`EpisodeTrace`) for the export's measures: a hand path, a goal in the state, gripper commands."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from faea.export.trace import EpisodeTrace
from faea.server import protocol

HZ = 20.0


def trace(hand: np.ndarray, goal: tuple[float, float, float], gripper: list[float], seed: int = 0) -> EpisodeTrace:
    """A made-up episode: the hand's path, a goal position in the state, the gripper commands."""
    steps = len(hand)
    head = protocol.TraceHead("reach", HZ, (), [], None, {}, steps)
    state = np.column_stack([hand, np.tile(goal, (steps, 1))])
    targets = np.column_stack([hand, np.zeros((steps, 3)), gripper])
    return EpisodeTrace(
        run=Path(f"runs/seed-{seed}"),
        episode={"benchmark": "fake", "task": "reach", "seed": seed},
        head=head,
        state_names=["hand_pos.x", "hand_pos.y", "hand_pos.z", "goal_pos.x", "goal_pos.y", "goal_pos.z"],
        state=state,
        hand_pos=hand,
        hand_quat=np.tile([1.0, 0.0, 0.0, 0.0], (steps, 1)),
        gripper=np.asarray(gripper),
        images={},
        action=targets,
        native=np.zeros((steps, 4)),
        reward=None,
        success=np.arange(steps) == steps - 1,
    )


def line(start: float, speed: float, steps: int = 20) -> np.ndarray:
    """A hand moving along x at `speed` m per control step."""
    return np.column_stack([start + speed * np.arange(steps), np.zeros(steps), np.full(steps, 0.2)])
