"""The action space: typed numbers, and the sentences a model reads generated from them."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from faea.contract import ActionSpace


def _space(**fields) -> ActionSpace:
    base = {
        "frame": "world",
        "position_low": (0, 0, 0),
        "position_high": (1, 1, 1),
        "control_hz": 20,
        "max_episode_steps": 100,
    }
    return ActionSpace(**{**base, **fields})


def test_the_sentences_come_from_the_fields():
    space = _space(orientation_control=True, yaw_range_deg=(-150, 150), closing_axis=(0, 1, 0), closing_steps=8)
    assert (
        space.gripper
        == "gripper in [-1, 1]: -1 fully open, +1 fully closed; the fingers close along the hand frame's y axis, in about 8 control steps"
    )
    assert "yaw from -150° to +150° of the reset yaw" in space.orientation
    described = space.describe()
    assert described["closing_axis"] == [0.0, 1.0, 0.0] and described["closing_steps"] == 8
    assert ActionSpace.model_validate(described) == space, "what the model reads is read back as the same space"


def test_a_target_is_clipped_to_the_box_and_the_reach():
    space = _space(reach_center=(0.5, 0.5, 0.5), reach_radii=(0.3, 0.3, 0.3))
    clipped = space.clip([2.0, 0.5, 0.5])
    assert clipped[0] == pytest.approx(0.8) and clipped[1] == pytest.approx(0.5)


def test_an_unknown_number_is_refused():
    with pytest.raises(ValidationError):
        ActionSpace(frame="w", position_low=(0, 0), position_high=(1, 1, 1), control_hz=20, max_episode_steps=1)
