"""What the model observes: the two observation modes, and which state fields are which.

``state`` (the default) is the privileged state every adapter reports. ``vision`` keeps only what
a robot knows without perception, as an agent on a real cell would:

* the state: proprioception (``hand_pos``, ``hand_rpy``, the gripper's reading) and the task's
  structured goal where the benchmark states it as a target point (``goal_pos``, ``<x>_goal_pos``:
  MetaWorld's and ManiSkill's goal positions, robosuite's bin compartments); no object pose, no
  joint position of a drawer or a door, no list of moving objects;
* the reset's scene: object names, joints' kinds and ranges, goal regions by name, and the goal
  (LIBERO's predicates); no sizes, poses, axes or handle positions;
* `get_obs(camera=...)`: RGB, depth, and the camera's intrinsics and extrinsics
  (`faea.adapters.sensing.CameraModel`), so pixels can be back-projected to metres.

Field roles (also used by `faea.server.session.perturb`): proprioception is every ``hand_*`` and
``gripper*`` field; goal fields are ``goal_pos`` and ``*_goal_pos``; an *object* is any other
``<name>_pos`` / ``<name>_rpy`` pair.
"""

from __future__ import annotations

from typing import Any, Literal

from faea.adapters.base import Adapter
from faea.contract.rotations import rpy

ObservationMode = Literal["state", "vision"]
MODES: tuple[str, ...] = ("state", "vision")
POSE_SUFFIXES = ("_pos", "_rpy")
# Joint fields that describe poses in space (dropped in vision mode); ranges and kinds stay.
_JOINT_POSES = ("axis", "anchor", "handle_pos", "open_direction", "on_direction")


def is_proprioception(field: str) -> bool:
    return field.startswith(("hand_", "gripper"))


def is_goal(field: str) -> bool:
    return field == "goal_pos" or field.endswith("_goal_pos")


def object_of(field: str) -> str | None:
    """The object a pose field belongs to (``cube_pos`` -> ``cube``), or None for any other field."""
    if is_proprioception(field) or is_goal(field):
        return None
    for suffix in POSE_SUFFIXES:
        if field.endswith(suffix) and len(field) > len(suffix):
            return field[: -len(suffix)]
    return None


def vision_state(adapter: Adapter, state: dict[str, Any]) -> dict[str, Any]:
    """The state of vision mode: proprioception and the structured goal (see the module docstring)."""
    kept = {k: v for k, v in state.items() if is_proprioception(k) or is_goal(k)}
    if "hand_rpy" not in kept:  # MetaWorld's state leaves the (fixed) hand rotation out
        kept = {"hand_pos": kept.get("hand_pos"), "hand_rpy": rpy(adapter.hand_rotation()), **kept}
    return kept


def vision_scene(scene: dict[str, Any]) -> dict[str, Any]:
    """The reset's scene in vision mode: names, joint kinds and ranges, and the goal; no poses or sizes."""
    geometry = scene.get("geometry", {})
    described: dict[str, Any] = {"objects": sorted(geometry.get("objects", {}))}
    if "joints" in geometry:
        described["joints"] = {
            name: {k: v for k, v in joint.items() if k not in _JOINT_POSES}
            for name, joint in geometry["joints"].items()
        }
    if "regions" in geometry:
        described["regions"] = {
            name: {k: v for k, v in region.items() if k in ("of", "joints")}
            for name, region in geometry["regions"].items()
        }
    return {**{k: v for k, v in scene.items() if k != "geometry"}, "geometry": described}


def view_fields(camera: str, view: Any) -> dict[str, Any]:
    """What get_obs adds to the state for a camera view (`protocol.ViewReply`): its model and asked pixels."""
    fields: dict[str, Any] = {}
    if view.camera is not None:
        fields["camera"] = {"name": camera, **view.camera}
        if view.depth is not None:
            fields["camera"]["depth_image"] = (
                "the second image: 16-bit grayscale PNG, millimetres along the optical axis, 0 = nothing in range"
            )
    if view.pixels:
        fields["pixels"] = view.pixels
    return fields


VISION_NOTE = (
    "vision-only: the state holds the hand, the gripper and the task's goal, not the objects; "
    "get_obs(camera=...) returns the RGB image, its depth and the camera's intrinsics and extrinsics "
    "(and, with pixels=[[u, v], ...], the depth and world position at those pixels)"
)
