"""The community LIBERO layout of LeRobot datasets (``HuggingFaceVLA/libero``, ``lerobot/libero``), so that
faea's LIBERO episodes merge with the datasets lerobot trains SmolVLA and π0 on (lerobot's own
``aggregate_datasets`` requires the same features, fps and robot type: tests/export/test_lerobot.py).

Per frame (docs/data.md cites the sources):

* ``observation.images.image`` (agentview) and ``observation.images.wrist_image`` (robot0_eye_in_hand):
  ``image`` dtype, (H, W, 3), 256x256 unless ``--image-size`` says otherwise. Like the community
  datasets, the frames are LIBERO's raw render turned 180° (``raw[::-1, ::-1]``, LIBERO's raw rows
  being OpenGL's), which is the true view mirrored left to right; lerobot's own LIBERO evaluation
  (``LiberoProcessorStep``) turns the simulator's images the same way;
* ``observation.state`` (8, float32): the hand's position (3, m), its rotation as an axis-angle vector
  (3, rad, robosuite's ``quat2axisangle``), the two finger joints (2, m), as lerobot builds it;
* ``action`` (7, float32): what LIBERO's env.step takes (OSC_POSE deltas in [-1, 1], gripper -1 open);
* the language instruction as the frame's task.

fps is 10, as the community datasets declare it, while every control step (20 Hz) is a frame, as in
theirs; `--fps` chooses a real rate instead (and a dataset that no longer merges with theirs).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faea.export.trace import EpisodeTrace

FPS = 10
SIZE = (256, 256)
CAMERAS = {"agentview": "observation.images.image", "robot0_eye_in_hand": "observation.images.wrist_image"}
_IMAGE_NAMES = ["height", "width", "channel"]
STATE_NAMES = {"motors": ["x", "y", "z", "rx", "ry", "rz", "rw", "gripper"]}  # the community datasets' labels
ACTION_NAMES = {"motors": ["x", "y", "z", "roll", "pitch", "yaw", "gripper"]}


def features(trace: EpisodeTrace) -> dict[str, Any]:
    missing = [c for c in CAMERAS if c not in trace.images]
    if missing or "robot0_gripper_qpos" not in trace.proprio:
        raise ValueError(f"the LIBERO layout needs the cameras {', '.join(CAMERAS)} and the robot's own readings")
    spec: dict[str, Any] = {}
    for camera, key in CAMERAS.items():
        shape = list(trace.images[camera].shape[1:])
        spec[key] = {"dtype": "image", "shape": shape, "names": _IMAGE_NAMES, "camera": camera}
    spec["observation.state"] = {"dtype": "float32", "shape": [8], "names": STATE_NAMES}
    spec["action"] = {"dtype": "float32", "shape": [7], "names": ACTION_NAMES}
    return spec


def frames(trace: EpisodeTrace, keep: np.ndarray) -> dict[str, np.ndarray]:
    from robosuite.utils.transform_utils import quat2axisangle  # lerobot's and LIBERO's conversion

    proprio = trace.proprio
    rotation = np.array([quat2axisangle(q.copy()) for q in proprio["robot0_eef_quat"]])
    state = np.hstack([proprio["robot0_eef_pos"], rotation, proprio["robot0_gripper_qpos"]])
    arrays = {key: np.ascontiguousarray(trace.images[camera][keep][:, :, ::-1]) for camera, key in CAMERAS.items()}
    arrays["observation.state"] = state[keep].astype(np.float32)
    arrays["action"] = trace.native[keep].astype(np.float32)
    return arrays
