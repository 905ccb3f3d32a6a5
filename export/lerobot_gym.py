"""The gym layout of LeRobot datasets: what `faea/Sim-v0` observes, and the action it takes.

A policy trained on this layout runs in the Gymnasium env (and through `faea eval`) as it is: its
inputs are the env's observation split in two, its output is the env's action. Per frame:

* ``observation.state`` (float32): the robot's own fields of the privileged state (`ROBOT_FIELDS`:
  ``hand_pos``, ``hand_rpy`` where the state has it, the gripper reading), in the state's order;
* ``observation.environment_state`` (float32): every other numeric field (objects, goals, joints);
* ``observation.images.<camera>`` (video), for each camera asked for (none by default: a state-based
  dataset);
* ``action`` (float32): the env's action, faea's abstraction: the end-effector target [x, y, z] (m),
  [roll, pitch, yaw] (deg) where the arm's orientation is controllable, then the gripper (-1 .. +1);
* ``native_action``: what the simulator received; ``next.reward``, ``next.success``, ``next.done``;
  the instruction as the frame's task.

Each feature's ``names`` are the state's own (``hand_pos.x``, ``object_pos.y``, ...), so that the
evaluation can check that a policy and a task observe the same fields. A task's state has its own
fields, so this layout holds one task per dataset: ``<out>/<benchmark>/<task>/``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from faea.export.trace import EpisodeTrace, state_layout
from faea.gym import action_names

ROBOT_FIELDS = ("hand_", "gripper")  # name prefixes of the robot's own state fields, in every adapter
STATE, ENVIRONMENT = "observation.state", "observation.environment_state"

Fields = list[tuple[str, int]]  # (state field, how many numbers), in the state's order


def split_fields(fields: Fields) -> tuple[Fields, Fields]:
    """(the robot's fields, the environment's fields), each in the state's order."""
    robot = [(n, s) for n, s in fields if n.startswith(ROBOT_FIELDS)]
    return robot, [(n, s) for n, s in fields if not n.startswith(ROBOT_FIELDS)]


def field_names(fields: Fields) -> list[str]:
    """One name per number: ``hand_pos.x``, ``gripper_opening``, ``object_pos.y`` (`trace.state_layout`'s)."""
    layout = state_layout({name: np.zeros(size) if size > 1 else 0.0 for name, size in fields})
    return [n for _, names in layout for n in names]


def vector(state: Mapping[str, Any], fields: Fields) -> np.ndarray:
    """The fields' numbers, concatenated as float32 (a missing field reads NaN)."""
    parts = [
        np.full(size, np.nan) if state.get(name) is None else np.asarray(state[name], dtype=np.float64).reshape(size)
        for name, size in fields
    ]
    return (np.concatenate(parts) if parts else np.zeros(0)).astype(np.float32)


def policy_inputs(state: Mapping[str, Any], fields: Fields) -> dict[str, np.ndarray]:
    """A state (a `faea/Sim-v0` observation, or a traced one) as this layout's two state features."""
    robot, environment = split_fields(fields)
    return {STATE: vector(state, robot), ENVIRONMENT: vector(state, environment)}


def image_key(camera: str) -> str:
    return f"observation.images.{camera}"


def split_names(names: list[str]) -> tuple[list[str], list[str]]:
    """A flattened state's names, as (the robot's, the environment's), each in the state's order."""
    robot = [n for n in names if n.startswith(ROBOT_FIELDS)]
    return robot, [n for n in names if not n.startswith(ROBOT_FIELDS)]


def features(trace: EpisodeTrace) -> dict[str, Any]:
    spec: dict[str, Any] = {}
    for camera, frames in trace.images.items():
        spec[image_key(camera)] = {
            "dtype": "video",
            "shape": list(frames.shape[1:]),
            "names": ["height", "width", "channels"],
            "camera": camera,
        }
    for key, names in zip((STATE, ENVIRONMENT), split_names(trace.state_names), strict=True):
        spec[key] = {"dtype": "float32", "shape": [len(names)], "names": names}
    names = action_names(trace.orientation_control)
    spec["action"] = {"dtype": "float32", "shape": [len(names)], "names": names}
    spec["native_action"] = {"dtype": "float32", "shape": [trace.native.shape[1]], "names": None}
    if trace.reward is not None:
        spec["next.reward"] = {"dtype": "float32", "shape": [1], "names": None}
    spec["next.success"] = {"dtype": "bool", "shape": [1], "names": None}
    spec["next.done"] = {"dtype": "bool", "shape": [1], "names": None}
    return spec


def env_action(trace: EpisodeTrace) -> np.ndarray:
    """The trace's abstract actions as `faea/Sim-v0` takes them (no orientation where it is not controllable)."""
    columns = [0, 1, 2, 3, 4, 5, 6] if trace.orientation_control else [0, 1, 2, 6]
    return trace.action[:, columns]


def frames(trace: EpisodeTrace, spec: dict[str, Any], keep: np.ndarray) -> dict[str, np.ndarray]:
    """Exactly the arrays the writer adds (frame t: control step keep[t])."""
    if split_names(trace.state_names) != (spec[STATE]["names"], spec[ENVIRONMENT]["names"]):
        raise ValueError(
            f"{trace.run}: its state has the fields {', '.join(trace.state_names)}, unlike the dataset's first "
            "episode; the gym layout holds one task's episodes"
        )
    arrays = {image_key(camera): images[keep] for camera, images in trace.images.items()}
    for key in (STATE, ENVIRONMENT):
        columns = [trace.state_names.index(n) for n in spec[key]["names"]]
        arrays[key] = trace.state[keep][:, columns].astype(np.float32)
    arrays["action"] = env_action(trace)[keep].astype(np.float32)
    arrays["native_action"] = trace.native[keep].astype(np.float32)
    return arrays
