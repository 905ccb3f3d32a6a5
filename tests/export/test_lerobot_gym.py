"""The gym layout's features and frames, from made-up episodes (the whole export, read back with
LeRobotDataset beside the env's own observation, is `tests/launcher/test_evaluate_lerobot.py`)."""

from __future__ import annotations

import numpy as np
import pytest

from faea.export.lerobot_gym import ENVIRONMENT, STATE, env_action, features, frames
from tests.export.episodes import trace


def test_the_state_splits_into_the_robot_and_the_rest_and_the_action_is_the_envs():
    episode = trace(np.tile([0.1, 0.2, 0.3], (5, 1)), (0.4, 0.5, 0.6), [-1.0, -1.0, 1.0, 1.0, 1.0])
    spec = features(episode)
    assert spec[STATE]["names"] == ["hand_pos.x", "hand_pos.y", "hand_pos.z"]
    assert spec[ENVIRONMENT]["names"] == ["goal_pos.x", "goal_pos.y", "goal_pos.z"]
    # The fake's action space has an orientation: x, y, z, roll, pitch, yaw, gripper.
    episode.orientation_control = True
    assert features(episode)["action"]["names"] == ["x", "y", "z", "roll", "pitch", "yaw", "gripper"]
    assert env_action(episode).shape == (5, 7)
    episode.orientation_control = False  # MetaWorld's: x, y, z, gripper
    spec = features(episode)
    assert spec["action"]["names"] == ["x", "y", "z", "gripper"] and "observation.images.top" not in spec
    arrays = frames(episode, spec, np.arange(0, 5, 2))
    assert np.allclose(arrays[STATE], [[0.1, 0.2, 0.3]] * 3) and np.allclose(arrays[ENVIRONMENT], [[0.4, 0.5, 0.6]] * 3)
    assert np.allclose(arrays["action"], [[0.1, 0.2, 0.3, -1.0], [0.1, 0.2, 0.3, 1.0], [0.1, 0.2, 0.3, 1.0]])
    assert arrays[STATE].dtype == np.float32 and arrays["native_action"].shape == (3, 4)


def test_an_episode_of_another_task_is_refused_in_a_dataset_of_one_task():
    first = trace(np.zeros((3, 3)), (0.4, 0.5, 0.6), [-1.0] * 3)
    spec = features(first)
    other = trace(np.zeros((3, 3)), (0.4, 0.5, 0.6), [-1.0] * 3)
    other.state_names = ["hand_pos.x", "hand_pos.y", "hand_pos.z", "cube_pos.x", "cube_pos.y", "cube_pos.z"]
    with pytest.raises(
        ValueError, match="unlike the dataset's first episode; the gym layout holds one task's episodes"
    ):
        frames(other, spec, np.arange(3))
