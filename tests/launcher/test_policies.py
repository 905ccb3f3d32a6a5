"""What `faea eval` checks of a LeRobot policy before a rollout: its inputs and output against the task's.

The policy's description is the one its server sends when it has loaded the policy
(`launcher/lerobot_policy_server.py`: shapes, and the names of its training dataset's features);
`tests/launcher/test_evaluate_lerobot.py` gets one from a real server."""

from __future__ import annotations

from pathlib import Path

import pytest

from faea.launcher.policies import LeRobotPolicy, PolicyError, Views

REACH = [("hand_pos", 3), ("gripper_opening", 1), ("object_pos", 3), ("goal_pos", 3)]  # MetaWorld's state fields
ROBOT = ["hand_pos.x", "hand_pos.y", "hand_pos.z", "gripper_opening"]
OBJECTS = ["object_pos.x", "object_pos.y", "object_pos.z", "goal_pos.x", "goal_pos.y", "goal_pos.z"]


def described(inputs: dict, action: dict) -> LeRobotPolicy:
    """A LeRobotPolicy as its first server leaves it: `ready` holds what the policy takes and gives."""
    policy = LeRobotPolicy.__new__(LeRobotPolicy)
    policy.name, policy.ready = "policies/reach", {"type": "act", "inputs": inputs, "action": action}
    return policy


def state(names: list[str] | None, size: int) -> dict:
    return {"shape": [size], "names": names}


def test_a_policy_made_for_the_task_passes():
    policy = described(
        {"observation.state": state(ROBOT, 4), "observation.environment_state": state(OBJECTS, 6)},
        {"shape": [4], "names": ["x", "y", "z", "gripper"]},
    )
    policy.check(REACH, ["x", "y", "z", "gripper"])
    assert policy.views() == Views()


def test_other_fields_another_action_or_an_input_faea_does_not_feed_are_refused_by_name():
    other = ["cube_pos.x", "cube_pos.y", "cube_pos.z", "goal_pos.x", "goal_pos.y", "goal_pos.z"]
    policy = described(
        {"observation.state": state(ROBOT, 4), "observation.environment_state": state(other, 6)},
        {"shape": [4], "names": ["x", "y", "z", "gripper"]},
    )
    with pytest.raises(
        PolicyError,
        match=r"trained on observation\.environment_state = \['cube_pos\.x'.*this task observes \['object_pos\.x'",
    ):
        policy.check(REACH, ["x", "y", "z", "gripper"])
    unnamed = described({"observation.state": state(None, 7)}, {"shape": [4], "names": None})
    with pytest.raises(PolicyError, match=r"observation\.state = \[7\].*was it trained on another task"):
        unnamed.check(REACH, ["x", "y", "z", "gripper"])
    rotating = described({"observation.state": state(ROBOT, 4)}, {"shape": [7], "names": None})
    with pytest.raises(PolicyError, match=r"acts with \[7\], but this task's env takes \['x', 'y', 'z', 'gripper'\]"):
        rotating.check(REACH, ["x", "y", "z", "gripper"])
    language = described(
        {"observation.state": state(ROBOT, 4), "observation.language": state(None, 8)}, {"shape": [4], "names": None}
    )
    with pytest.raises(PolicyError, match=r"takes observation\.language: faea eval feeds LeRobot policies"):
        language.check(REACH, ["x", "y", "z", "gripper"])


def test_a_policy_on_images_names_its_cameras_and_their_size():
    image = {"shape": [3, 96, 128], "names": ["height", "width", "channels"]}
    policy = described(
        {"observation.state": state(ROBOT, 4), "observation.images.corner": image}, {"shape": [4], "names": None}
    )
    policy.check(REACH, ["x", "y", "z", "gripper"])
    assert policy.views() == Views(("corner",), (128, 96))
    two = described({"observation.images.corner": image, "observation.images.top": {"shape": [3, 64, 64]}}, {})
    with pytest.raises(PolicyError, match="images of different sizes"):
        two.views()


def test_a_folder_without_a_policy_says_what_lerobot_train_writes(tmp_path: Path):
    with pytest.raises(
        PolicyError, match=r"no config\.json and model\.safetensors .*checkpoints/last/pretrained_model"
    ):
        LeRobotPolicy(tmp_path)
