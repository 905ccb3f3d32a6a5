"""MetaWorld's own expert policies, translated to absolute-target `step` calls."""

from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np

from faea.contract import ResetResult
from faea.contract.rotations import matrix_to_quat, rpy_to_matrix
from faea.skills import Chain, TryReport, move
from faea.skills.failure import Failure

# Control steps between re-plans, per try: coarse first (few tool calls), finer on a retry.
STEPS_PER_CALL_SCHEDULE = (5, 2, 1)


def covers(task: str) -> bool:
    return task.endswith("-v3")


class MetaWorldExpert:
    """MetaWorld's own expert policy (`metaworld.policies`), translated to absolute targets.

    Most experts compute a desired hand position and then a P-controlled delta toward it; we send
    that desired position as the target and let the adapter's controller move there for a few
    control steps before asking again. Experts that shape the delta directly (drawer-open, reach)
    are translated step by step: target = hand + delta / gain reproduces their native action exactly.
    """

    def __init__(self, task: str, steps_per_call: int = 5) -> None:
        # MuJoCo picks its GL backend at import; the agent renders nothing, but metaworld pulls mujoco in.
        os.environ.setdefault("MUJOCO_GL", "egl")
        from metaworld.policies import ENV_POLICY_MAP

        self.policy = ENV_POLICY_MAP[task]()
        self.gain = 0.0  # the controller's gain, from reset's action space
        self.steps_per_call = steps_per_call
        self.failure: Failure | None = None  # never: the plan has no skill that gives up
        self.notes: list[str] = []
        self._desired = getattr(self.policy, "_desired_pos", None) or getattr(self.policy, "_desired_xyz", None)

    def start(self, opening: ResetResult, attempt: int, previous: TryReport | None) -> None:
        """Re-plan more often on each retry: the expert's targets are then closer to its own loop."""
        self.gain = float(opening.action.position_gain or 0.0)
        self.steps_per_call = STEPS_PER_CALL_SCHEDULE[min(attempt, len(STEPS_PER_CALL_SCHEDULE)) - 1]

    @staticmethod
    def observation(state: dict[str, Any]) -> np.ndarray:
        """Rebuild MetaWorld's 39-number observation from our named state fields."""

        def quat(name: str) -> np.ndarray:
            return matrix_to_quat(rpy_to_matrix(state[name])) if name in state else np.zeros(4)

        current = np.concatenate(
            [
                state["hand_pos"],
                [state["gripper_opening"]],
                state["object_pos"],
                quat("object_rpy"),
                state.get("object2_pos", [0.0] * 3),
                quat("object2_rpy"),
            ]
        )
        return np.concatenate([current, current, state["goal_pos"]])

    def next_move(self, state: dict[str, Any]) -> Chain:
        obs = self.observation(state)
        with warnings.catch_warnings():  # the experts warn whenever their delta exceeds the clip
            warnings.simplefilter("ignore", UserWarning)
            native = self.policy.get_action(obs)
        gripper = float(np.clip(native[3], -1.0, 1.0))
        hand = obs[:3]
        if self._desired is not None:
            target = np.asarray(self._desired(self.policy._parse_obs(obs)), dtype=np.float64)
            if target.shape == (3,):
                return [move([round(float(v), 4) for v in target], gripper, self.steps_per_call)]
        target = hand + np.clip(native[:3], -1.0, 1.0) / self.gain
        return [move([float(v) for v in target], gripper, 1)]
