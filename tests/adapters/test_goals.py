"""Every task of MetaWorld, ManiSkill and robosuite states its goal in faea's vocabulary, or says why it
cannot; the statements are checked against the vocabulary here, without a simulator (a reset checks
that they name what its geometry lists: `ResetResult`'s validator, in every reset the server makes)."""

from __future__ import annotations

from faea.adapters import maniskill_goals, metaworld_goals, robosuite_goals
from faea.adapters.maniskill_setup import TASKS as MANISKILL_TASKS
from faea.adapters.metaworld_tasks import INSTRUCTIONS
from faea.adapters.robosuite_suite import TASKS as ROBOSUITE_TASKS
from faea.contract.goals import Predicate, PredicateName
from faea.contract.results import Goal


def test_each_metaworld_task_states_its_goal_with_the_goal_as_a_region():
    assert set(metaworld_goals.GOALS) == set(INSTRUCTIONS), "all 50, and no others"
    for task in INSTRUCTIONS:
        goal = Goal.model_validate(metaworld_goals.stated_goal(task))
        assert goal.predicates and not goal.unstated, task
        region = metaworld_goals.goal_region(task)
        not_a_distance = task in ("assembly-v3", "disassemble-v3", "hammer-v3")  # hooked, higher, driven in
        assert bool(region) != not_a_distance, f"{task}: a goal checked by a distance has its radius"
    fixed = [t for t in INSTRUCTIONS if not metaworld_goals.loose(t)]
    assert {"drawer-open-v3", "button-press-v3", "door-open-v3", "window-close-v3"} <= set(fixed)
    reach = Goal.model_validate(metaworld_goals.stated_goal("reach-v3")).predicates
    assert reach == [Predicate.of("HandAt", "goal")]


def test_each_maniskill_task_states_its_goal_or_says_why_not():
    for task, _, _ in MANISKILL_TASKS:
        goal = Goal.model_validate(maniskill_goals.stated_goal(task, "object"))
        assert bool(goal.predicates) != bool(goal.unstated), task
    assert sorted(maniskill_goals.UNSTATED) == ["AssemblingKits-v1", "TurnFaucet-v1"]
    pyramid = Goal.model_validate(maniskill_goals.stated_goal("StackPyramid-v1", "object")).predicates
    assert pyramid is not None and pyramid[1] == Predicate.of("On", "cubeC", ["cubeA", "cubeB"])


def test_each_robosuite_task_states_its_goal_over_the_objects_its_state_reports():
    objects = {"PickPlace": ["Milk", "Bread", "Cereal", "Can"], "NutAssembly": ["SquareNut", "RoundNut"]}
    for task in ROBOSUITE_TASKS:
        placed = objects.get(task, [task.removeprefix("PickPlace")] if task.startswith("PickPlace") else [])
        if task.startswith("NutAssembly") and task != "NutAssembly":
            placed = [f"{task.removeprefix('NutAssembly')}Nut"]
        goal = Goal.model_validate(robosuite_goals.stated_goal(task, placed))
        assert goal.predicates, task
    pick_place = Goal.model_validate(robosuite_goals.stated_goal("PickPlace", objects["PickPlace"])).predicates
    assert pick_place is not None and [p.name for p in pick_place] == [PredicateName.IN] * 4
    assert Goal.model_validate(robosuite_goals.stated_goal("Door", [])).predicates == [Predicate.of("Open", "door")]
