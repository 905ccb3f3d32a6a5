"""How `reset` describes a knob for the hand that turns it (adapters/libero_scene.py), on a small
MuJoCo model built here: the same MuJoCo LIBERO runs on, without a LIBERO scene."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from faea.adapters.libero_scene import grip_of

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
