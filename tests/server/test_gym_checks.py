"""``gymnasium.make_vec("faea/Sim-v0", vectorization_mode="async")``: each sub-env a process of its own,
seeded per sub-env, passing `check_vector_env`; and the check catching sub-envs that autoreset to one scene."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import pytest

from faea.gym import FaeaSimEnv, check_vector_env

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # gymnasium's notes on unbounded boxes


def test_make_vec_with_two_async_sub_envs_passes_its_checks(tmp_path: Path):
    envs = gymnasium.make_vec(
        "faea/Sim-v0",
        num_envs=2,
        vectorization_mode="async",
        benchmark="metaworld",
        task="reach-v3",
        out=str(tmp_path),
        max_episode_steps=3,  # gymnasium's TimeLimit: episodes end within the check's steps, so they autoreset
    )
    try:
        check_vector_env(envs)
        obs, _ = envs.reset(seed=[11, 12])
        single = FaeaSimEnv("metaworld", "reach-v3", out=str(tmp_path / "single"))
        try:
            for index, seed in enumerate((11, 12)):  # a sub-env's scene is the single env's of that seed
                alone, _ = single.reset(seed=seed)
                assert np.array_equal(obs["goal_pos"][index], alone["goal_pos"])
        finally:
            single.close()
    finally:
        envs.close()
    sessions = sorted(p for p in tmp_path.iterdir() if p.name.startswith("gym-metaworld-reach-v3"))
    assert len(sessions) == 2, "one session folder per sub-env"


class RepeatingEnv(FaeaSimEnv):
    """The env as it was before seeds per sub-env: an unseeded reset repeated the env's own seed."""

    def _scene_seed(self, seed: int | None) -> int:
        return self._seed if seed is None else seed


def test_the_check_catches_sub_envs_that_autoreset_to_one_scene(tmp_path: Path):
    def make() -> gymnasium.Env:
        return gymnasium.wrappers.TimeLimit(RepeatingEnv("fake", "reach", out=str(tmp_path)), max_episode_steps=2)

    envs = gymnasium.vector.SyncVectorEnv([make, make])
    try:
        with pytest.raises(AssertionError, match="autoresets repeated scenes"):
            check_vector_env(envs)
    finally:
        envs.close()
