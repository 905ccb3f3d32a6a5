"""The LIBERO adapter: catalogue, init states, privileged state, action conversion, speed."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from faea.adapters.base import Action, FixedScenes, SimulatorError, UnknownTaskError
from faea.adapters.registry import get_benchmark


@pytest.fixture(scope="module")
def libero():
    return get_benchmark("libero")


@pytest.fixture(scope="module")
def goal_adapter(libero):
    adapter = libero.make("libero_goal/0")  # "open the middle layer of the drawer": a kitchen scene
    yield adapter
    adapter.close()


def test_catalogue_has_the_papers_suites_and_the_perturbed_ones(libero):
    tasks = libero.tasks()
    counts = Counter(t.suite for t in tasks)
    for suite, n in {
        "libero_spatial": 10,
        "libero_object": 10,
        "libero_goal": 10,
        "libero_90": 90,
        "libero_10": 10,
    }.items():
        assert counts[suite] == n
    for perturbation in ("object", "swap", "lan", "task"):  # LIBERO-PRO: objects, positions, language
        assert counts[f"libero_object_{perturbation}"] == 10
    assert tasks[0].id == "libero_spatial/0" and len({t.id for t in tasks}) == len(tasks)
    by_id = {t.id: t for t in tasks}
    assert by_id["libero_object/3"].instruction == "pick the bbq sauce and place it in the basket"
    # The instruction is the BDDL file's own: a language perturbation changes it, not the scene.
    assert by_id["libero_object_lan/0"].instruction != by_id["libero_object/0"].instruction


def test_unknown_task_names_the_nearest_ids_and_where_the_list_is(libero):
    with pytest.raises(
        UnknownTaskError, match=r"did you mean 'libero_object/1'.*`faea tasks --benchmark libero` lists all"
    ):
        libero.make("libero_object/10")


def test_seed_selects_a_fixed_init_state_and_bad_seeds_are_refused(goal_adapter):
    goal_adapter.reset(0)
    first = goal_adapter.state()
    goal_adapter.reset(1)
    assert goal_adapter.state() != first
    goal_adapter.reset(0)
    assert goal_adapter.state() == first
    with pytest.raises(SimulatorError, match=r"use a seed in 0\.\.49"):
        goal_adapter.reset(50)
    assert isinstance(goal_adapter, FixedScenes) and goal_adapter.scene_count == 50


def test_state_names_objects_fixtures_articulations_and_goal_regions(goal_adapter):
    goal_adapter.reset(0)
    state = goal_adapter.state()
    for field in ("hand_pos", "hand_rpy", "gripper_opening", "akita_black_bowl_1_pos", "plate_1_rpy"):
        assert field in state
    assert "wooden_cabinet_1_pos" not in state, "a fixture never moves: its pose is in the scene, once"
    fixture = goal_adapter.scene()["geometry"]["objects"]["wooden_cabinet_1"]
    assert {"pos", "rpy", "size", "center"} <= set(fixture)
    assert state["wooden_cabinet_1_middle_level_qpos"] == 0.0  # the drawer the task opens, closed
    assert "flat_stove_1_button_qpos" in state
    assert "wooden_cabinet_1_middle_region_pos" in state  # the region the goal names
    assert not any("to_robot0" in k or k.endswith("-state") for k in state)  # LIBERO's duplicates dropped
    assert 0.07 < state["gripper_opening"] + 0.04 < 0.09  # half open after reset: 0.04 m
    assert goal_adapter.success() is False


def test_open_drawer_init_state_is_visible(libero):
    adapter = libero.make("libero_90/0")  # "close the top drawer of the cabinet": it starts open
    try:
        adapter.reset(0)
        assert adapter.state()["wooden_cabinet_1_top_level_qpos"] < -0.1
    finally:
        adapter.close()


def test_hand_reaches_an_unobstructed_target_within_millimetres(goal_adapter):
    for offset in ([0.08, -0.05, 0.06], [0.0, 0.1, 0.1], [-0.1, 0.0, 0.05]):
        goal_adapter.reset(0)
        target = goal_adapter.hand_position() + offset
        for _ in range(40):
            goal_adapter.apply(Action(tuple(target), -1.0))
        assert np.linalg.norm(goal_adapter.hand_position() - target) < 0.003, offset


def test_gripper_closes_and_opens(goal_adapter):
    goal_adapter.reset(0)
    hold = tuple(goal_adapter.hand_position())
    for _ in range(10):
        goal_adapter.apply(Action(hold, 1.0))
    closed = goal_adapter.state()["gripper_opening"]
    for _ in range(12):
        goal_adapter.apply(Action(hold, -1.0))
    assert closed < 0.005 and goal_adapter.state()["gripper_opening"] > 0.07


def test_reset_reuses_the_simulator(goal_adapter):
    sim = goal_adapter._env.sim
    for seed in range(3):
        goal_adapter.reset(seed)
    assert goal_adapter._env.sim is sim, "no rebuild from XML (its speed is measured in bench/libero_speed.py)"


def test_render_is_an_rgb_image(goal_adapter):
    image = goal_adapter.render("agentview", 96, 64)
    assert image.shape == (64, 96, 3) and image.dtype == np.uint8 and image.std() > 10
