"""Honest workspaces (every advertised corner reached) and settled resets, on every simulator."""

from __future__ import annotations

import numpy as np
import pytest

from faea.adapters import driver
from faea.adapters.base import Action
from faea.adapters.conformance import check_reach, workspace_probes
from faea.adapters.registry import get_benchmark
from tests.conftest import import_or_skip

# One LIBERO task per scene family (table, floor, kitchen, living room, study, coffee table).
LIBERO_FAMILIES = ["libero_spatial/7", "libero_object/0", "libero_90/0", "libero_90/46", "libero_90/73", "libero_10/0"]


def _make(benchmark: str, task: str):
    if benchmark in ("libero", "robosuite"):
        import_or_skip("robosuite", "robosuite and LIBERO (faea[libero]) are not installed")
    if benchmark == "maniskill":
        from tests.adapters.test_maniskill import require_maniskill

        require_maniskill()
    return get_benchmark(benchmark).make(task)


@pytest.mark.parametrize(
    ("benchmark", "task"),
    [
        ("fake", "pick-place"),
        ("metaworld", "reach-v3"),
        ("metaworld", "hand-insert-v3"),  # its box reaches below the table (into the hole)
        ("robosuite", "Lift"),
        ("robosuite", "PickPlace"),
        ("maniskill", "PickCube-v1"),
        ("maniskill", "RollBall-v1"),  # a turned robot base
        *[("libero", task) for task in LIBERO_FAMILIES],
    ],
)
def test_every_advertised_corner_and_face_centre_is_reached(benchmark: str, task: str):
    adapter = _make(benchmark, task)
    try:
        problems, blocked = check_reach(adapter)
    finally:
        adapter.close()
    assert problems == [], problems
    assert len(blocked) <= 5, f"most probes must be reachable, not just excused by obstacles: {blocked}"


def test_workspace_probes_lie_inside_the_workspace():
    spec = get_benchmark("metaworld").make("reach-v3").action_spec
    for point in workspace_probes(spec):
        assert np.all(point >= np.asarray(spec.position_low) - 1e-9)
        assert np.all(point <= np.asarray(spec.position_high) + 1e-9)
        radii = np.asarray(spec.reach_radii)
        assert np.linalg.norm((point - np.asarray(spec.reach_center)) / radii) <= 1.0 + 1e-6


@pytest.mark.parametrize("task", LIBERO_FAMILIES)
def test_after_a_settled_libero_reset_one_raw_step_moves_no_object_more_than_1_mm(task: str):
    adapter = _make("libero", task)
    try:
        for seed in (0, 1):
            settled = driver.reset_settled(adapter, seed)
            assert settled <= driver.SETTLE_CAP
            bodies = adapter._objects
            before = {name: adapter._arm.data.xpos[body].copy() for name, body in bodies.items()}
            adapter.apply(Action(position=tuple(float(v) for v in adapter.hand_position()), gripper=-1.0))
            moved = {
                name: float(np.linalg.norm(adapter._arm.data.xpos[body] - before[name]))
                for name, body in bodies.items()
            }
            assert max(moved.values()) <= 0.001, (seed, settled, moved)
            assert "moving" not in driver.observed_state(adapter)
    finally:
        adapter.close()


def test_a_reset_that_is_already_at_rest_runs_no_settle_steps():
    adapter = get_benchmark("metaworld").make("pick-place-v3")
    try:
        assert driver.reset_settled(adapter, 3) == 0
    finally:
        adapter.close()
