"""LIBERO's own HDF5 layout, so that faea's episodes sit beside LIBERO's official datasets.

The layout is the one LIBERO's ``scripts/create_dataset.py`` writes (Lifelong-Robot-Learning/LIBERO
at 8f1084e; docs/data.md cites the lines), and LIBERO's loader reads with robomimic's
``SequenceDataset``::

    data                  attrs: env_name, problem_info (JSON), macros_image_convention "opengl",
                                 bddl_file_name, bddl_file_content, env_args (JSON: type 1, env_name,
                                 problem_name, bddl_file, env_kwargs), num_demos, total; faea (JSON)
    data/demo_N           attrs: num_samples, model_file, init_state (= states[0]); faea's own:
                                 seed, instruction, source_run, episode_digest, settle_steps
      actions        (T, 7)   what LIBERO's env.step takes: OSC_POSE deltas in [-1, 1], gripper -1 open
      states         (T, 1+nq+nv)  robosuite's flattened MuJoCo state before each step
      robot_states   (T, 9)   gripper qpos (2), eef position (3), eef quaternion [x, y, z, w]
      rewards, dones (T,)     uint8, 1 at the last step (where success first holds)
      obs/agentview_rgb, obs/eye_in_hand_rgb  (T, H, W, 3) uint8, OpenGL's row order (bottom row first)
      obs/ee_states  (T, 6)   eef position and axis-angle; obs/ee_pos, obs/ee_ori its halves
      obs/gripper_states (T, 2), obs/joint_states (T, 7)

One difference, on purpose: faea records each observation *before* the action of its step (as a policy
sees it), where LIBERO's script records the one after it; the first frame is the settled scene.
Replaying ``actions`` in LIBERO's own env from ``states[0]`` reproduces the success
(tests/export/test_hdf5.py).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from faea.export.trace import EpisodeTrace
from faea.server.files import now

CAMERAS = {"agentview": "agentview_rgb", "robot0_eye_in_hand": "eye_in_hand_rgb"}


def _axis_angle(quats_xyzw: np.ndarray) -> np.ndarray:
    from robosuite.utils.transform_utils import quat2axisangle  # LIBERO's own conversion

    return np.array([quat2axisangle(q.copy()) for q in quats_xyzw], dtype=np.float64)


def describe(data: Any, trace: EpisodeTrace, provenance: dict[str, Any]) -> None:
    environment = trace.head.environment
    width = height = None
    if trace.images:
        height, width = next(iter(trace.images.values())).shape[1:3]
    problem = environment.get("problem_info", {})
    kwargs = {
        "robots": ["Panda"],
        "controller_configs": environment.get("controller_configs", {}),
        "bddl_file_name": environment.get("bddl_file_name", ""),
        "has_renderer": False,
        "has_offscreen_renderer": True,
        "ignore_done": True,
        "use_camera_obs": True,
        "camera_depths": False,
        "camera_names": ["robot0_eye_in_hand", "agentview"],
        "reward_shaping": True,
        "control_freq": round(trace.head.control_hz),
        "camera_heights": height,
        "camera_widths": width,
        "camera_segmentations": None,
    }
    data.attrs["env_name"] = environment.get("env_name", "")
    data.attrs["problem_info"] = json.dumps(problem)
    data.attrs["macros_image_convention"] = "opengl"
    data.attrs["bddl_file_name"] = environment.get("bddl_file_name", "")
    data.attrs["bddl_file_content"] = environment.get("bddl", "")
    data.attrs["env_args"] = json.dumps(
        {
            "type": 1,
            "env_name": environment.get("env_name", ""),
            "problem_name": problem.get("problem_name"),
            "bddl_file": environment.get("bddl_file_name", ""),
            "env_kwargs": kwargs,
        }
    )
    data.attrs["faea"] = json.dumps({**provenance, "written_at": now()})


def write_demo(demo: Any, trace: EpisodeTrace) -> None:
    steps, proprio = trace.steps, trace.proprio
    missing = [c for c in CAMERAS if c not in trace.images]
    if missing or "robot0_gripper_qpos" not in proprio:
        raise ValueError(f"LIBERO's layout needs the cameras {', '.join(CAMERAS)} and the robot's own readings")
    states = np.stack([np.asarray(s, dtype=np.float64) for s in trace.sim_states[:steps]])
    demo.attrs["num_samples"] = steps
    demo.attrs["model_file"] = trace.head.environment.get("model_file", "")
    demo.attrs["init_state"] = states[0]
    demo.attrs["seed"] = int(trace.episode["seed"])
    demo.attrs["instruction"] = trace.head.instruction
    demo.attrs["source_run"] = str(trace.run)
    demo.attrs["episode_digest"] = str(trace.episode.get("actions_digest", ""))
    demo.attrs["settle_steps"] = len(trace.head.settle)
    demo.attrs["max_episode_steps"] = int(trace.episode.get("max_episode_steps", steps))
    demo.create_dataset("actions", data=trace.native.astype(np.float64))
    demo.create_dataset("states", data=states)
    eef_pos, eef_quat, gripper = proprio["robot0_eef_pos"], proprio["robot0_eef_quat"], proprio["robot0_gripper_qpos"]
    demo.create_dataset("robot_states", data=np.hstack([gripper, eef_pos, eef_quat]))
    last = np.zeros(steps, dtype=np.uint8)
    last[-1] = 1
    demo.create_dataset("rewards", data=last)
    demo.create_dataset("dones", data=last)
    obs = demo.create_group("obs")
    for camera, key in CAMERAS.items():
        frames = np.ascontiguousarray(trace.images[camera][:, ::-1])  # OpenGL's rows: bottom first
        obs.create_dataset(key, data=frames, compression="gzip", compression_opts=4, chunks=True)
    orientation = _axis_angle(eef_quat)
    obs.create_dataset("ee_states", data=np.hstack([eef_pos, orientation]))
    obs.create_dataset("ee_pos", data=eef_pos)
    obs.create_dataset("ee_ori", data=orientation)
    obs.create_dataset("gripper_states", data=gripper)
    obs.create_dataset("joint_states", data=proprio["robot0_joint_pos"])
