"""HDF5 datasets: one file per task, one ``data/demo_N`` group per episode, in the benchmark's own layout.

LIBERO episodes are written in LIBERO's official layout (`faea.export.hdf5_libero`). The others in
robomimic's (its docs/datasets/overview.md), which robomimic's ``SequenceDataset`` reads::

    data                    attrs: total (frames), env_args (JSON: env_name, type, env_kwargs), faea (JSON),
                                   macros_image_convention
    data/demo_N             attrs: num_samples, model_file (the scene's MuJoCo XML, where there is one),
                                   seed, instruction, source_run, episode_digest, settle_steps, outcome
                                   ("success"; with --include-failures, a failed try's "failed" or "spoiled")
      actions   (T, A)      the native actions the adapter sent (MetaWorld 4-D, robosuite OSC 7-D in [-1, 1])
      states    (T, S)      the simulator's full state before each step (`Restorable.sim_state`)
      rewards   (T,)        the benchmark's reward after each step (0 where it has none)
      dones     (T,)        1 at the last step
      success   (T,)        the benchmark's success after each step
      abstract_actions (T, 7)  faea's action: target x y z (m), roll pitch yaw (deg), gripper [-1, 1]
      obs/<camera>_image (T, H, W, 3) uint8: robosuite's row order (OpenGL's, bottom row first, as
                            robosuite and robomimic's robosuite datasets store them), MetaWorld upright
      obs/robot0_eef_pos (T, 3), obs/robot0_eef_quat (T, 4) [x, y, z, w]: robosuite's own readings where
                            the adapter gives them (with robot0_gripper_qpos, robot0_joint_pos, robot0_joint_vel),
                            else faea's hand (and obs/robot0_gripper_opening (T, 1))
      obs/object (T, n)     the named privileged state, flattened (attr ``names``)

A replay sets ``states[0]`` in a simulator reset to the demo's seed and steps ``actions``
(`faea.export.verify.replay_demo`; `faea replay FILE.hdf5`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from faea.export import hdf5_libero
from faea.export.trace import EpisodeTrace
from faea.server.files import now


def _quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    return wxyz[:, [1, 2, 3, 0]]


def _env_args(trace: EpisodeTrace) -> dict[str, Any]:
    environment = trace.head.environment
    return {
        "env_name": environment.get("env_name", trace.episode["task"]),
        "type": environment.get("env_type", 2),
        "env_kwargs": environment.get("env_kwargs", {}),
    }


def append_demo(path: Path, trace: EpisodeTrace, provenance: dict[str, Any]) -> str:
    """Add one episode to the task's file (created with its first); returns the demo's name."""
    import h5py

    path.parent.mkdir(parents=True, exist_ok=True)
    libero = trace.episode["benchmark"] == "libero"
    with h5py.File(path, "a") as f:
        data = f.require_group("data")
        if "env_args" not in data.attrs:
            (hdf5_libero.describe if libero else _describe)(data, trace, provenance)
        name = f"demo_{len(data.keys())}"
        demo = data.create_group(name)
        (hdf5_libero.write_demo if libero else _write_demo)(demo, trace)
        # The flag of `faea export --include-failures`: "success", or how a failed try ended.
        demo.attrs["outcome"] = str(trace.episode.get("outcome", "success"))
        data.attrs["total"] = int(data.attrs.get("total", 0)) + trace.steps
        data.attrs["num_demos"] = len(data.keys())
    return name


def _opengl_rows(trace: EpisodeTrace) -> bool:
    """robosuite stores camera images in OpenGL's row order (its macros.IMAGE_CONVENTION "opengl")."""
    return trace.episode["benchmark"] == "robosuite"


def _describe(data: Any, trace: EpisodeTrace, provenance: dict[str, Any]) -> None:
    data.attrs["env_args"] = json.dumps(_env_args(trace))
    data.attrs["faea"] = json.dumps({**provenance, "written_at": now()})
    data.attrs["macros_image_convention"] = "opengl" if _opengl_rows(trace) else "opencv"


def _write_demo(demo: Any, trace: EpisodeTrace) -> None:
    steps = trace.steps
    demo.attrs["num_samples"] = steps
    demo.attrs["model_file"] = trace.head.environment.get("model_file", "")
    demo.attrs["seed"] = int(trace.episode["seed"])
    demo.attrs["instruction"] = trace.head.instruction
    demo.attrs["source_run"] = str(trace.run)
    demo.attrs["episode_digest"] = str(trace.episode.get("actions_digest", ""))
    demo.attrs["settle_steps"] = len(trace.head.settle)
    demo.attrs["max_episode_steps"] = int(trace.episode.get("max_episode_steps", steps))
    demo.attrs["control_hz"] = float(trace.head.control_hz)
    demo.create_dataset("actions", data=trace.native.astype(np.float64))
    demo.create_dataset("states", data=np.stack([np.asarray(s, dtype=np.float64) for s in trace.sim_states[:steps]]))
    rewards = trace.reward if trace.reward is not None else np.zeros(steps)
    demo.create_dataset("rewards", data=rewards.astype(np.float64))
    dones = np.zeros(steps, dtype=np.uint8)
    dones[-1] = 1
    demo.create_dataset("dones", data=dones)
    demo.create_dataset("success", data=trace.success.astype(np.uint8))
    demo.create_dataset("abstract_actions", data=trace.action.astype(np.float64))
    obs = demo.create_group("obs")
    for camera, frames in trace.images.items():
        rows = np.ascontiguousarray(frames[:, ::-1]) if _opengl_rows(trace) else frames
        obs.create_dataset(f"{camera}_image", data=rows, compression="gzip", compression_opts=4, chunks=True)
    if trace.proprio:  # the benchmark's own readings, under its own names
        for name, values in trace.proprio.items():
            obs.create_dataset(name, data=values)
    else:
        obs.create_dataset("robot0_eef_pos", data=trace.hand_pos)
        obs.create_dataset("robot0_eef_quat", data=_quat_xyzw(trace.hand_quat))
        obs.create_dataset("robot0_gripper_opening", data=trace.gripper[:, None])
    state = obs.create_dataset("object", data=trace.state)
    state.attrs["names"] = json.dumps(trace.state_names)


def task_file_name(task: str) -> str:
    return task.replace("/", "_") + ".hdf5"
