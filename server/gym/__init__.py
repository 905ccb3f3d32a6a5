"""The Gymnasium face of faea: ``import faea.gym`` registers ``faea/Sim-v0`` (`FaeaSimEnv`, docs/gymnasium.md).

    import gymnasium
    import faea.gym

    env = gymnasium.make("faea/Sim-v0", benchmark="metaworld", task="pick-place-v3")
    envs = gymnasium.make_vec("faea/Sim-v0", num_envs=2, vectorization_mode="async", benchmark="fake", task="reach")
    faea.gym.check_vector_env(envs)

The env runs a real session of the server (`faea.server.session.session.SimSession`), so its rollouts
are logged, replayed and exported like an agent's. (`faea.server.gym_env` is the old name of `faea.gym.env`.)
"""

from faea.gym.checks import check_vector_env
from faea.gym.env import ENV_ID, FaeaSimEnv, action_names, register

__all__ = ["ENV_ID", "FaeaSimEnv", "action_names", "check_vector_env", "register"]

register()
