"""robomimic / LIBERO-style HDF5: one file per task, one ``data/demo_N`` group per episode.

Layout (robomimic's, which LIBERO's datasets share)::

    data                    attrs: total (frames), env_args (JSON: env_name, type, env_kwargs), faea (JSON)
    data/demo_N             attrs: num_samples, model_file (the scene's MuJoCo XML, where there is one),
                                   seed, instruction, source_run, episode_digest, settle_steps
      actions   (T, A)      the native actions the adapter sent (MetaWorld 4-D, robosuite/LIBERO OSC 7-D)
      states    (T, S)      the simulator's full state before each step (`Restorable.sim_state`)
      rewards   (T,)        the benchmark's reward after each step (0 where it has none)
      dones     (T,)        1 at the last step
      success   (T,)        the benchmark's success after each step
      abstract_actions (T, 7)  faea's action: target x y z (m), roll pitch yaw (deg), gripper [-1, 1]
      obs/<camera>_image (T, H, W, 3) uint8, row 0 at the top
      obs/robot0_eef_pos (T, 3), obs/robot0_eef_quat (T, 4) [x, y, z, w], obs/robot0_gripper_opening (T, 1)
      obs/object (T, n)     the named privileged state, flattened (attr ``names``)

LIBERO files also carry LIBERO's attributes on ``data``: ``bddl_file_name``, ``bddl_file_content``,
``problem_info`` (JSON) and ``env_info``. A replay sets ``states[0]`` in a simulator reset to the
demo's seed and steps ``actions`` (`faea.export.verify.replay_demo`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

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
    with h5py.File(path, "a") as f:
        data = f.require_group("data")
        if "env_args" not in data.attrs:
            _describe(data, trace, provenance)
        name = f"demo_{len(data.keys())}"
        _write_demo(data.create_group(name), trace)
        data.attrs["total"] = int(data.attrs.get("total", 0)) + trace.steps
    return name


def _describe(data: Any, trace: EpisodeTrace, provenance: dict[str, Any]) -> None:
    data.attrs["env_args"] = json.dumps(_env_args(trace))
    data.attrs["faea"] = json.dumps({**provenance, "written_at": now()})
    data.attrs["macros_image_convention"] = "opencv"  # row 0 at the top (LIBERO's own files: "opengl")
    environment = trace.head.environment
    if "bddl" in environment:  # LIBERO's attributes
        data.attrs["bddl_file_name"] = environment.get("bddl_file_name", "")
        data.attrs["bddl_file_content"] = environment["bddl"]
        data.attrs["problem_info"] = json.dumps(environment.get("problem_info", {}))
        data.attrs["env_info"] = json.dumps(environment.get("env_kwargs", {}))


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
        obs.create_dataset(f"{camera}_image", data=frames, compression="gzip", compression_opts=4, chunks=True)
    obs.create_dataset("robot0_eef_pos", data=trace.hand_pos)
    obs.create_dataset("robot0_eef_quat", data=_quat_xyzw(trace.hand_quat))
    obs.create_dataset("robot0_gripper_opening", data=trace.gripper[:, None])
    state = obs.create_dataset("object", data=trace.state)
    state.attrs["names"] = json.dumps(trace.state_names)


def task_file_name(task: str) -> str:
    return task.replace("/", "_") + ".hdf5"
