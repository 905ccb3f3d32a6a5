"""The old name of `faea.gym.checks`."""

from faea.gym.checks import check_seeds, check_spaces, check_steps, check_vector_env

__all__ = ["check_seeds", "check_spaces", "check_steps", "check_vector_env"]
