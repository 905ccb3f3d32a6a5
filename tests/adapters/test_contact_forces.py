"""Contact sensing for the safety supervisor on each real simulator: the hand pressed into the table.

Driven through the adapter directly (below the workspace the tools would clip to), the hand
presses on the table: a static body, with a net force of newtons to hundreds of newtons.
"""

from __future__ import annotations

import numpy as np
import pytest

from faea.adapters.base import Action
from faea.adapters.registry import get_benchmark
from faea.adapters.sensing import ContactSensing
from tests.adapters.test_depth_cameras import _available

CASES = [("metaworld", "pick-place-v3", "tablelink", 5.0), ("robosuite", "Lift", "table", 50.0)]
CASES.append(("maniskill", "PickCube-v1", "scene-0_table-workspace", 20.0))


@pytest.mark.parametrize(("benchmark", "task", "table", "least"), CASES)
def test_the_hand_pressed_into_the_table_is_a_static_contact(benchmark: str, task: str, table: str, least: float):
    _available(benchmark)
    adapter = get_benchmark(benchmark).make(task)
    try:
        assert isinstance(adapter, ContactSensing)
        adapter.reset(1)
        assert not [c for c in adapter.robot_contact_forces() if c.force > 1.0], "nothing presses at rest"
        hand = adapter.hand_position()
        down = (float(hand[0]) - 0.15, float(hand[1]), -1.0)  # beside the object, through the table
        strongest = 0.0
        for _ in range(40):
            adapter.apply(Action(position=down, gripper=-1.0))
            pressing = [c for c in adapter.robot_contact_forces() if c.body == table]
            strongest = max([strongest, *(c.force for c in pressing)])
            assert all(c.static for c in pressing), "the table is welded to the world"
        assert strongest > least and np.isfinite(strongest), strongest
    finally:
        adapter.close()
