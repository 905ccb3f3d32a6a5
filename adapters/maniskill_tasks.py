"""What ManiSkill's tasks are made of and when they succeed, for the scene description at reset.

Kept apart from the adapter: sizes are read from each live actor's collision shapes (the same
numbers as the tasks' constants, checked on all eleven offline tasks), and the success conditions
are ManiSkill's ``evaluate()`` (mani-skill 3.0.1) in words, with their thresholds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.adapters.base import ActionSpec, rounded
from faea.adapters.maniskill_goals import goal_regions, mark_unreachable, stated_goal

SUCCESS: dict[str, str] = {
    "PickCube-v1": "the cube's centre within 0.025 m of goal_pos, and the robot at rest (joint speeds <= 0.2 rad/s)",
    "PushCube-v1": "the cube's centre within 0.1 m of goal_pos horizontally, still on the table (z < 0.025)",
    "PullCube-v1": "the cube's centre within 0.1 m of goal_pos horizontally",
    "LiftPegUpright-v1": (
        "the peg standing on its end: its long axis vertical (ManiSkill checks |Euler-XYZ z angle| within "
        "0.08 rad of 90°) and its centre 0.12 m (half its length) above the table, within 5 mm"
    ),
    "StackCube-v1": (
        "cubeA on cubeB: centres within 0.033 m horizontally and 0.04 m (±5 mm) apart vertically; cubeA at rest "
        "and not grasped"
    ),
    "PokeCube-v1": "the cube's centre within 0.05 m of goal_pos horizontally (pushed with the peg), robot at rest",
    "RollBall-v1": "the ball's centre within 0.1 m of goal_pos horizontally (passing through counts)",
    "PlaceSphere-v1": (
        "the sphere resting in the bin: within 5 mm of bin_pos horizontally and 0.0225 m (±5 mm) above it; "
        "at rest and not grasped"
    ),
    "StackPyramid-v1": (
        "cubeA beside cubeB (centres within 0.062 m horizontally), cubeC on both (within 0.062 m of each "
        "horizontally and more than 0.02 m higher); A and C at rest and not grasped"
    ),
    "PegInsertionSide-v1": (
        "the peg's head (its +x end) inside the hole: in the hole's frame (box_hole_pos/_rpy, axis x) at x >= "
        "-0.015 m and |y|, |z| <= box_hole_radius"
    ),
    "PlugCharger-v1": "the charger within 5 mm of goal_pos and within 0.2 rad (11°) of goal_rpy",
    "PullCubeTool-v1": "the cube within 0.6 m of the robot base horizontally (pull it in with the L-shaped tool)",
    "PickSingleYCB-v1": "the object's centre within 0.025 m of goal_pos, and the robot at rest",
    "TurnFaucet-v1": "the faucet handle turned to its target angle",
    "AssemblingKits-v1": "the shape in its slot: within 0.02 m and 4° of the slot's pose",
}

# The same conditions as numbers (`faea.contract.results.Thresholds`), ManiSkill's own values.
THRESHOLDS: dict[str, dict[str, Any]] = {
    "PickCube-v1": {"distance_m": 0.025, "at_rest": True},
    "PushCube-v1": {"horizontal_m": 0.1, "below_m": 0.025},
    "PullCube-v1": {"horizontal_m": 0.1},
    "LiftPegUpright-v1": {"angle_rad": 0.08, "above_m": 0.12, "vertical_tolerance_m": 0.005},
    "StackCube-v1": {"horizontal_m": 0.033, "above_m": 0.04, "vertical_tolerance_m": 0.005, "at_rest": True},
    "PokeCube-v1": {"horizontal_m": 0.05, "at_rest": True},
    "RollBall-v1": {"horizontal_m": 0.1},
    "PlaceSphere-v1": {"horizontal_m": 0.005, "above_m": 0.0225, "vertical_tolerance_m": 0.005, "at_rest": True},
    "StackPyramid-v1": {"horizontal_m": 0.062, "above_m": 0.02, "at_rest": True},
    "PlugCharger-v1": {"distance_m": 0.005, "angle_rad": 0.2},
    "PullCubeTool-v1": {"horizontal_m": 0.6},
    "PickSingleYCB-v1": {"distance_m": 0.025, "at_rest": True},
    "AssemblingKits-v1": {"distance_m": 0.02, "angle_rad": 0.0698},
}

# Scene actor names that the state knows by another name.
_RENAMED = {"box_with_hole": "box"}
# Actors whose size is no concern of the agent (markers, the table, the ground).
_SKIPPED = ("goal", "table", "ground", "scene-builder")


def actor_box(actor: Any) -> dict[str, Any] | None:
    """``{"size", "center"}`` of an actor's collision shapes in its own frame, or None if it has none."""
    import sapien.physx as physx
    from mani_skill.utils.geometry.trimesh_utils import get_component_meshes, merge_meshes

    entity = actor._objs[0]
    meshes = [
        mesh
        for component in entity.components
        if isinstance(component, physx.PhysxRigidBaseComponent)
        for mesh in get_component_meshes(component)
    ]
    if not meshes:
        return None
    low, high = np.asarray(merge_meshes(meshes).bounds, dtype=np.float64)
    return {"size": rounded((high - low) / 2), "center": rounded((high + low) / 2)}


def _actors(env: Any, object_name: str) -> dict[str, Any]:
    """The scene's actors by the names the state uses (``obj`` is renamed; merged views preferred)."""
    actors: dict[str, Any] = {}
    for attribute, state_name in (("peg", "peg"), ("box", "box")):  # PegInsertionSide merges its parts
        if hasattr(env, attribute) and not isinstance(getattr(env, attribute), np.ndarray):
            actors[state_name] = getattr(env, attribute)
    for name, actor in env.scene.actors.items():
        base = name.rsplit("_", 1)[0] if name.endswith("_0") else name
        base = _RENAMED.get(base, base)
        if base in actors or any(base.startswith(skip) for skip in _SKIPPED):
            continue
        actors[object_name if base == "obj" else base] = actor
    return actors


def task_scene(task_id: str, env: Any, object_name: str, state: dict[str, Any], spec: ActionSpec) -> dict[str, Any]:
    """``{"geometry": ..., "goal": ...}`` for a live ManiSkill env (after its reset): the actors' boxes, the
    goal regions, and the goal in faea's vocabulary with ManiSkill's condition in words and numbers."""
    objects = {}
    for name, actor in _actors(env, object_name).items():
        try:
            box = actor_box(actor)
        except (AttributeError, IndexError, AssertionError):  # an actor of an unusual kind: leave it out
            box = None
        if box is not None:
            objects[name] = box
    mark_unreachable(objects, state, spec)
    geometry: dict[str, Any] = {"objects": objects}
    regions = goal_regions(task_id, state, spec)
    if regions:
        geometry["regions"] = regions
    goal: dict[str, Any] = stated_goal(task_id, object_name)
    if task_id in SUCCESS:
        goal["success"] = SUCCESS[task_id]
    if task_id in THRESHOLDS:
        goal["thresholds"] = THRESHOLDS[task_id]
    return {"geometry": geometry, "goal": goal}
