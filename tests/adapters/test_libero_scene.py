"""How `reset` describes a knob for the hand that turns it (adapters/libero_scene.py), on a small
MuJoCo model built here: the same MuJoCo LIBERO runs on, without a LIBERO scene."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from faea.adapters.libero_scene import checked_range, grip_of

# A knob like LIBERO's flat stove's: a box lying on its side (its own z half-extent, 3.5 cm, runs
# horizontally, along world -y), so that its height (2.4 cm up from 0.9 m) is not its z size; and a
# lower disc under it, which is not what the fingers close on.
KNOB = """
<mujoco>
  <worldbody>
    <body name="knob" pos="0.1 0.2 0.9" euler="0 0 {yaw}">
      <joint name="knob_joint" type="hinge" axis="0 0 1"/>
      <geom name="bar" type="box" size="0.012 0.024 0.035" euler="90 0 0"/>
      <geom name="disc" type="cylinder" size="0.03 0.004" pos="0 0 -0.02"/>
    </body>
  </worldbody>
</mujoco>
"""


def knob_grip(yaw: float) -> dict:
    model = mujoco.MjModel.from_xml_string(KNOB.format(yaw=yaw))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return grip_of(model, data, model.joint("knob_joint").id)


def test_a_knob_s_top_is_its_highest_point_in_the_world_not_its_own_z_size():
    assert knob_grip(0.0)["top"] == pytest.approx(0.924, abs=1e-3)


@pytest.mark.parametrize("yaw", [0.0, 30.0, 90.0, 145.0])
def test_a_knob_s_bar_is_the_long_axis_of_its_top_in_the_world(yaw: float):
    # The box's 3.5 cm side lies along world -y, turned with the body by `yaw` about z.
    theta = np.radians(yaw)
    long_side = np.array([np.sin(theta), -np.cos(theta), 0.0])
    grip = knob_grip(yaw)
    assert abs(float(np.dot(grip["bar"], long_side))) == pytest.approx(1.0, abs=1e-3)
    assert grip["top"] == pytest.approx(0.924, abs=1e-3)


def test_a_round_knob_has_no_bar():
    round_knob = KNOB.format(yaw=0.0).replace('type="box" size="0.012 0.024 0.035"', 'type="cylinder" size="0.02 0.02"')
    model = mujoco.MjModel.from_xml_string(round_knob)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    grip = grip_of(model, data, model.joint("knob_joint").id)
    assert "bar" not in grip and grip["top"] == pytest.approx(0.92, abs=1e-3)


class TwoSidedDoor:
    """A door whose check bounds both ends of its open range, with no check for closed."""

    def __init__(self) -> None:
        self.object_properties: dict = {"vis_site_names": {}}

    def is_open(self, qpos: float) -> bool:
        return 1.0 <= qpos <= 1.5

    def is_close(self, qpos: float) -> bool:
        raise NotImplementedError


def test_a_joint_s_ranges_are_reported_as_libero_s_own_checks_test_them():
    from libero.libero.envs.objects import get_object_dict

    objects = get_object_dict()
    microwave, stove, drawer = objects["microwave"](), objects["flat_stove"](), objects["wooden_cabinet"]()
    # A microwave pressed past its 0 limit is still closed; a stove at exactly 0 is not yet off.
    assert checked_range(microwave, "closed", [-0.005, 0.0]) == [-0.005, None]
    assert checked_range(microwave, "open", [-2.094, -1.3]) == [None, -1.3]
    assert checked_range(stove, "off", [-0.005, 0.0]) == [None, 0.0]
    assert checked_range(stove, "on", [0.5, 2.1]) == [0.5, None]
    assert checked_range(drawer, "open", [-0.16, -0.14]) == [None, -0.14]
    assert checked_range(drawer, "closed", [0.0, 0.005]) == [0.0, None]
    assert microwave.is_close(0.04) and not stove.turn_off(0.0)


def test_probing_a_stove_s_checks_leaves_its_burner_marker_as_it_was():
    from libero.libero.envs.objects import get_object_dict

    stove = get_object_dict()["flat_stove"]()
    stove.turn_on(1.0)  # the marker now shows the burner lit
    before = dict(stove.object_properties["vis_site_names"])
    checked_range(stove, "off", [-0.005, 0.0])
    checked_range(stove, "on", [0.5, 2.1])
    assert stove.object_properties["vis_site_names"] == before and before["burner"][1] is True


def test_a_two_sided_check_keeps_both_ends_and_a_missing_check_keeps_the_stated_range():
    door = TwoSidedDoor()
    assert checked_range(door, "open", [1.0, 1.5]) == [1.0, 1.5]
    assert checked_range(door, "closed", [0.0, 0.01]) == [0.0, 0.01]
