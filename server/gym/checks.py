"""A conformance check for vector envs of ``faea/Sim-v0``, in the spirit of Gymnasium's env_checker.

    envs = gymnasium.make_vec("faea/Sim-v0", num_envs=2, vectorization_mode="async",
                              benchmark="metaworld", task="reach-v3", max_episode_steps=3)
    check_vector_env(envs)

`check_vector_env` raises `AssertionError`, saying what broke, unless the vector env:

* has batched spaces that are its sub-envs' own, each sub-env in a process of its own;
* seeds per sub-env: ``reset(seed=[a, b])`` gives sub-env 0 scene a and sub-env 1 scene b (the same
  seed twice gives the same scene twice, two seeds two scenes), ``reset(seed=S)`` gives S, S + 1, ...,
  and the same seeds again give the same observations;
* steps: observations in the space, rewards float of shape (N,), terminated and truncated bool;
* autoresets to new scenes: a sub-env whose episode ended resets to a scene drawn from its own seed's
  sequence, never one another sub-env runs (this part needs episodes that end within `steps`: make the
  env with a small ``max_episode_steps``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AsyncVectorEnv, VectorEnv
from gymnasium.vector.utils import batch_space


def _sub_env(observation: dict[str, Any], index: int) -> dict[str, Any]:
    return {k: _sub_env(v, index) if isinstance(v, dict) else v[index] for k, v in observation.items()}


def check_spaces(envs: VectorEnv) -> None:
    n = envs.num_envs
    single_obs, single_action = envs.get_attr("observation_space"), envs.get_attr("action_space")
    assert all(space == envs.single_observation_space for space in single_obs), "a sub-env's observation space differs"
    assert all(space == envs.single_action_space for space in single_action), "a sub-env's action space differs"
    assert envs.observation_space == batch_space(envs.single_observation_space, n), (
        "the observation space is not batched"
    )
    assert envs.action_space == batch_space(envs.single_action_space, n), "the action space is not batched"
    if isinstance(envs, AsyncVectorEnv):
        assert len({process.pid for process in envs.processes}) == n, "each sub-env must have a process of its own"
    folders = envs.get_attr("session_dir")
    assert len(set(folders)) == n, f"sub-envs share a session folder: {folders}"


def check_seeds(envs: VectorEnv, seed: int) -> None:
    n = envs.num_envs
    seeds = [seed + 7 * i for i in range(n)]
    first, infos = envs.reset(seed=seeds)
    assert first in envs.observation_space, "reset(seed=[...]) gave an observation outside the observation space"
    assert list(infos["seed"]) == seeds, f"reset(seed={seeds}) ran the scenes {list(infos['seed'])}"
    if n > 1:
        assert not data_equivalence(_sub_env(first, 0), _sub_env(first, 1)), "two seeds gave the same scene"
    again, _ = envs.reset(seed=seeds)
    assert data_equivalence(first, again), f"reset(seed={seeds}) twice gave different observations"
    same, _ = envs.reset(seed=[seeds[0]] * n)
    for index in range(n):
        assert data_equivalence(_sub_env(same, index), _sub_env(first, 0)), f"sub-env {index} did not run seed {seed}"
    _, infos = envs.reset(seed=seed)
    assert list(infos["seed"]) == [seed + i for i in range(n)], f"reset(seed={seed}) ran {list(infos['seed'])}"


def check_steps(envs: VectorEnv, steps: int) -> list[list[int]]:
    """Step with sampled actions; returns the scenes each sub-env ran (its first, then each autoreset's)."""
    n = envs.num_envs
    envs.action_space.seed(0)
    _, infos = envs.reset(seed=100)
    scenes = [[int(s)] for s in infos["seed"]]
    for _ in range(steps):
        obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
        assert obs in envs.observation_space, "step gave an observation outside the observation space"
        assert np.asarray(rewards).shape == (n,) and np.asarray(rewards).dtype.kind == "f", "rewards: N floats"
        for flags in (terminated, truncated):
            assert np.asarray(flags).shape == (n,) and np.asarray(flags).dtype == bool, "terminated/truncated: N bools"
        for index in np.flatnonzero(infos.get("_seed", np.zeros(n, dtype=bool))):  # sub-envs that autoreset
            scenes[index].append(int(infos["seed"][index]))
    return scenes


def check_vector_env(envs: VectorEnv, seed: int = 3, steps: int = 8) -> None:
    """Check `envs` (a vector env of ``faea/Sim-v0``); raises `AssertionError` saying what broke."""
    check_spaces(envs)
    check_seeds(envs, seed)
    scenes = check_steps(envs, steps)
    runs = [s for sub in scenes for s in sub]
    if all(len(sub) > 1 for sub in scenes):
        assert len(set(runs)) == len(runs), f"autoresets repeated scenes, per sub-env: {scenes}"
