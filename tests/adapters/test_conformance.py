"""Every registered adapter whose simulator is installed passes the conformance check."""

from __future__ import annotations

import numpy as np
import pytest

from faea.adapters.base import Action
from faea.adapters.conformance import check_adapter, check_benchmark
from faea.adapters.fake import FakeAdapter, FakeBenchmark
from faea.adapters.registry import benchmark_names, get_benchmark
from tests.conftest import require_maniskill

METAWORLD_TASKS = [t.id for t in get_benchmark("metaworld").tasks()]
ROBOSUITE_TASKS = [t.id for t in get_benchmark("robosuite").tasks()]
# The full LIBERO catalogue (389 tasks) takes about 25 min to check on 2 cores: CI checks one task
# per scene family instead (the full run is reported in docs/libero.md). The core suites have
# their own scenes (floor, kitchen, living room, study: libero_90/73); libero_goal/0 and
# libero_90/0 have articulated fixtures (drawers, a stove knob); the LIBERO-PRO perturbations
# change objects (object), positions (swap) and the scene (with_mug).
LIBERO_SAMPLE = [
    "libero_spatial/0",
    "libero_object/0",
    "libero_goal/0",
    "libero_90/0",
    "libero_90/73",
    "libero_10/0",
    "libero_object_object/0",
    "libero_goal_swap/0",
    "libero_spatial_with_mug/0",
]
# ManiSkill: one offline task here (about 30 s with Mesa's lavapipe on 2 cores); tests/adapters/
# test_maniskill.py runs the same check on all 11 offline tasks of the paper.
MANISKILL_SAMPLE = ["PickCube-v1"]
# What this file checks, per registered benchmark: a benchmark registered without a row here fails
# test_every_registered_benchmark_is_covered.
COVERED = {
    "fake": ["pick-place", "reach"],
    "metaworld": METAWORLD_TASKS,
    "robosuite": ROBOSUITE_TASKS,
    "libero": LIBERO_SAMPLE,
    "maniskill": MANISKILL_SAMPLE,
}


def test_fake_conforms():
    assert check_benchmark("fake") == {task: [] for task in COVERED["fake"]}  # fault tasks are left out


@pytest.mark.parametrize("task", METAWORLD_TASKS)
def test_metaworld_task_conforms(task):
    assert check_benchmark("metaworld", [task]) == {task: []}


@pytest.mark.parametrize("task", ROBOSUITE_TASKS)
def test_robosuite_task_conforms(task):
    assert check_benchmark("robosuite", [task]) == {task: []}


@pytest.mark.parametrize("task", LIBERO_SAMPLE)
def test_libero_task_conforms(task):
    assert check_benchmark("libero", [task]) == {task: []}


@pytest.mark.parametrize("task", MANISKILL_SAMPLE)
def test_maniskill_task_conforms(task):
    require_maniskill()  # SAPIEN needs a Vulkan device (Mesa's lavapipe here): skipped without, failed in CI
    assert check_benchmark("maniskill", [task]) == {task: []}


def test_every_registered_benchmark_is_covered():
    # Exactly: a benchmark registered without conformance cases in this file fails here.
    assert sorted(benchmark_names()) == sorted(COVERED)
    for name, tasks in COVERED.items():
        catalogue = {t.id for t in get_benchmark(name).tasks()}
        assert tasks and set(tasks) <= catalogue, f"{name}: {sorted(set(tasks) - catalogue)} are not its tasks"
    assert len(METAWORLD_TASKS) == 50
    assert len(ROBOSUITE_TASKS) == 12
    libero_suites = {t.suite for t in get_benchmark("libero").tasks()}
    assert {task.split("/")[0] for task in LIBERO_SAMPLE} <= libero_suites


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
