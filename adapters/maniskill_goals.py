"""ManiSkill's goals in faea's goal vocabulary (`faea.contract.goals`), from each task's ``evaluate()``.

Each task's predicates name the state's objects and goal regions (`goal` for ``goal_pos``, a hole by
its state name); the goal regions get their size from the task's own thresholds, and a region or an
object lying outside the hand's workspace is marked so (``reachable: false``, ``graspable: false``:
the skill table then pushes it, with a tool where the hand cannot get behind it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.adapters.base import ActionSpec, outside_workspace, rounded
from faea.contract.goals import Predicate

OBJECT = "{object}"  # the task's own object (PickSingleYCB names it by its model)

# task -> the goal's predicates as (name, arguments...)
GOALS: dict[str, tuple[tuple[Any, ...], ...]] = {
    "PickCube-v1": (("At", "cube", "goal"),),
    "PushCube-v1": (("At", "cube", "goal"),),
    "PullCube-v1": (("At", "cube", "goal"),),
    "LiftPegUpright-v1": (("Upright", "peg"),),
    "StackCube-v1": (("On", "cubeA", "cubeB"),),
    "PokeCube-v1": (("At", "cube", "goal"),),  # ManiSkill checks the cube at the goal, however it got there
    "RollBall-v1": (("At", "ball", "goal"),),
    "PlaceSphere-v1": (("In", "sphere", "bin"),),
    "StackPyramid-v1": (("Beside", "cubeA", "cubeB"), ("On", "cubeC", ["cubeA", "cubeB"])),
    "PegInsertionSide-v1": (("Inserted", "peg", "box_hole"),),
    "PlugCharger-v1": (("Inserted", "charger", "goal"),),
    "PullCubeTool-v1": (("At", "cube", "near_base"),),
    "PickSingleYCB-v1": (("At", OBJECT, "goal"),),
}
UNSTATED = {
    "TurnFaucet-v1": "the faucet's target angle and its joint are not in reset's geometry (no joints are described)",
    "AssemblingKits-v1": "the kit's slot is not in the state (only the shape's pose is)",
}
# The goal regions each task's success tests, with their size (m): a radius, or the horizontal one.
GOAL_RADIUS = {
    "PickCube-v1": 0.025,
    "PushCube-v1": 0.1,
    "PullCube-v1": 0.1,
    "PokeCube-v1": 0.05,
    "RollBall-v1": 0.1,
    "PlugCharger-v1": 0.005,
    "PickSingleYCB-v1": 0.025,
}
NEAR_BASE = 0.6  # PullCubeTool: the cube within this of the robot base horizontally


def stated_goal(task_id: str, object_name: str) -> dict[str, Any]:
    """``{"predicates": [...]}`` for the task (``{"unstated": why}`` where the vocabulary cannot state it)."""
    if task_id in UNSTATED:
        return {"unstated": UNSTATED[task_id]}
    stated = []
    for name, *arguments in GOALS.get(task_id, ()):
        named = [object_name if a == OBJECT else a for a in arguments]
        stated.append(Predicate.of(name, *named).model_dump(mode="json", exclude_none=True))
    return {"predicates": stated} if stated else {"unstated": "no goal is stated for this task yet"}


def goal_regions(task_id: str, state: dict[str, Any], spec: ActionSpec) -> dict[str, Any]:
    """The goal regions and points the task's predicates name, each marked where the hand cannot reach it."""
    regions: dict[str, Any] = {}
    if task_id in GOAL_RADIUS:
        regions["goal"] = {"radius": GOAL_RADIUS[task_id]}
        if task_id == "PlugCharger-v1":
            regions["goal"]["of"] = "receptacle"
    if task_id == "PegInsertionSide-v1" and "box_hole_radius" in state:
        regions["box_hole"] = {"radius": state["box_hole_radius"], "of": "box"}
    if task_id == "PullCubeTool-v1" and spec.base_position is not None:
        regions["near_base"] = {"radius": NEAR_BASE, "pos": rounded(np.asarray(spec.base_position))}
    for name, entry in regions.items():
        where = entry.get("pos", state.get(f"{name}_pos"))
        if where is not None and name != "near_base" and outside_workspace(spec, where):
            entry["reachable"] = False
    return regions


def mark_unreachable(objects: dict[str, Any], state: dict[str, Any], spec: ActionSpec) -> None:
    """Objects that lie outside the hand's workspace are not graspable where they are."""
    for name, entry in objects.items():
        where = state.get(f"{name}_pos")
        if where is not None and outside_workspace(spec, where):
            entry["graspable"] = False
