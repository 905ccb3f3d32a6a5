"""Every registered adapter whose simulator is installed passes the conformance check."""

from __future__ import annotations

import numpy as np
import pytest

from faea.adapters.base import Action
from faea.adapters.conformance import check_adapter, check_benchmark
from faea.adapters.fake import FakeAdapter, FakeBenchmark
from faea.adapters.registry import benchmark_names, get_benchmark

METAWORLD_TASKS = [t.id for t in get_benchmark("metaworld").tasks()]


def test_fake_conforms():
    assert check_benchmark("fake") == {"pick-place": [], "reach": []}


@pytest.mark.parametrize("task", METAWORLD_TASKS)
def test_metaworld_task_conforms(task):
    assert check_benchmark("metaworld", [task]) == {task: []}


def test_every_registered_benchmark_is_covered():
    assert benchmark_names() == ["fake", "metaworld"]
    assert len(METAWORLD_TASKS) == 50


def test_the_check_catches_a_nondeterministic_adapter():
    class Drifting(FakeAdapter):
        def reset(self, seed: int) -> None:
            super().reset(seed + np.random.randint(1000))

    problems = check_adapter(Drifting(FakeBenchmark().tasks()[0]))
    assert any("different" in p for p in problems)


def test_the_check_catches_non_finite_state_and_bad_images():
    class Broken(FakeAdapter):
        def state(self):
            return {**super().state(), "bad": float("nan")}

        def render(self, camera, width, height):
            return np.zeros((width, height), dtype=np.uint8)

    problems = check_adapter(Broken(FakeBenchmark().tasks()[0]))
    assert any("'bad' is not finite" in p for p in problems)
    assert any("render(" in p for p in problems)


def test_metaworld_reaches_a_target_within_millimetres():
    adapter = get_benchmark("metaworld").make("reach-v3")
    try:
        adapter.reset(0)
        target = adapter.hand_position() + np.array([0.08, -0.05, 0.06])
        for _ in range(60):
            adapter.apply(Action(tuple(target), -1.0))
        assert np.linalg.norm(adapter.hand_position() - target) < 0.003
    finally:
        adapter.close()
