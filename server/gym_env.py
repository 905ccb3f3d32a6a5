"""The old name of `faea.gym.env` (``import faea.server.gym_env`` still registers ``faea/Sim-v0``)."""

from faea.gym import register
from faea.gym.env import ENV_ID, SEED_RANGE, FaeaSimEnv, action_names

__all__ = ["ENV_ID", "SEED_RANGE", "FaeaSimEnv", "action_names", "register"]
