"""ManiSkill's own trajectory format, as its `RecordEpisode` wrapper writes it.

Per task, two pairs of the same episodes, ``trajectory.none.<control mode>.physx_cpu.h5`` and the
``.json`` beside it: ``pd_ee_pose`` (the native actions faea sent) and ``pd_joint_pos`` (the same
steps as the arm's joint drive targets that pd_ee_pose's IK set, plus the gripper command: both
controllers drive the joints with the same gains, so the physics is the same). Each
episode ``traj_<id>`` holds every ``env.step`` since ``env.reset(seed=...)``: the settle steps first
(faea holds the hand still until the scene is at rest), then the episode's steps, so ManiSkill's
own ``python -m mani_skill.trajectory.replay_trajectory`` reproduces it from the reset alone, and
converts it: new observations with ``-o rgb`` (or state, pointcloud, ...), and, from the
pd_joint_pos file, other control modes with ``-c pd_ee_delta_pose`` and the like. Datasets:
``actions`` (T, 7) pd_ee_pose (TCP position in the robot base frame, intrinsic XYZ Euler angles,
gripper +1 open) or (T, 8) pd_joint_pos (radians, gripper), ``terminated``, ``truncated``, ``success``,
``rewards``, ``env_states`` (T + 1: actors and articulations, ManiSkill's ``get_state_dict``). The
JSON has ``env_info`` (env_id, env_kwargs, max_episode_steps), ``episodes`` (episode_id,
episode_seed, reset_kwargs, control_mode, elapsed_steps, info) and faea's provenance per episode.

ManiSkill converts control modes only from ``pd_joint_pos`` and ``pd_joint_delta_pos``
(`mani_skill.trajectory.utils.actions.conversion`): hence the second file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from faea.export.trace import EpisodeTrace
from faea.server.files import now, write_json

CONTROL_MODES = ("pd_ee_pose", "pd_joint_pos")


def trajectory_name(control_mode: str) -> str:
    return f"trajectory.none.{control_mode}.physx_cpu"


def _stack(states: list[Any]) -> Any:
    """A list of nested state dicts as one nested dict of stacked arrays."""
    first = states[0]
    if isinstance(first, dict):
        return {key: _stack([s[key] for s in states]) for key in first}
    return np.stack([np.asarray(s, dtype=np.float32) for s in states])


def _add(group: Any, name: str, value: Any) -> None:
    if isinstance(value, dict):
        sub = group.create_group(name, track_order=True)
        for key, item in value.items():
            _add(sub, key, item)
    else:
        group.create_dataset(name, data=value)


def episode_arrays(trace: EpisodeTrace, control_mode: str = "pd_ee_pose") -> dict[str, Any] | None:
    """Everything since the reset: the settle steps, then the traced ones; None when the steps
    cannot be given in `control_mode`."""
    settle = trace.head.settle
    if control_mode == "pd_ee_pose":
        actions = [s.native for s in settle] + list(map(tuple, trace.native))
    else:
        if trace.joint_action is None or any(s.joint_action is None for s in settle):
            return None
        actions = [s.joint_action for s in settle] + list(map(tuple, trace.joint_action))
    successes = [s.success for s in settle] + trace.success.tolist()
    traced_rewards = trace.reward.tolist() if trace.reward is not None else [0.0] * trace.steps
    rewards = [s.reward or 0.0 for s in settle] + traced_rewards
    states = [trace.head.reset_sim_state] + [s.sim_state for s in settle] + trace.sim_states[1:]
    return {
        "actions": np.asarray(actions, dtype=np.float32),
        "success": np.asarray(successes, dtype=bool),
        "rewards": np.asarray(rewards, dtype=np.float32),
        "env_states": _stack(states),
    }


def append_trajectory(folder: Path, trace: EpisodeTrace, provenance: dict[str, Any]) -> str:
    """Add one episode to the task's trajectory pairs, one per control mode the steps can be given
    in (created with the first episode); returns ``traj_<id>``."""
    folder.mkdir(parents=True, exist_ok=True)
    name = ""
    for control_mode in CONTROL_MODES:
        arrays = episode_arrays(trace, control_mode)
        if arrays is not None:
            name = _append(folder / f"{trajectory_name(control_mode)}.h5", control_mode, arrays, trace, provenance)
    return name


def _append(
    h5_path: Path, control_mode: str, arrays: dict[str, Any], trace: EpisodeTrace, provenance: dict[str, Any]
) -> str:
    import h5py

    json_path = h5_path.with_suffix(".json")
    info = json.loads(json_path.read_text()) if json_path.exists() else _info(trace, provenance, control_mode)
    steps = len(arrays["actions"])
    episode_id = len(info["episodes"])
    with h5py.File(h5_path, "a") as f:
        group = f.create_group(f"traj_{episode_id}", track_order=True)
        group.create_dataset("actions", data=arrays["actions"], dtype=np.float32)
        group.create_dataset("terminated", data=arrays["success"], dtype=bool)
        group.create_dataset("truncated", data=np.zeros(steps, dtype=bool), dtype=bool)
        group.create_dataset("success", data=arrays["success"], dtype=bool)
        group.create_dataset("rewards", data=arrays["rewards"], dtype=np.float32)
        _add(group, "env_states", arrays["env_states"])
    seed = int(trace.episode["seed"])
    info["episodes"].append(
        {
            "episode_id": episode_id,
            "episode_seed": seed,
            "reset_kwargs": {"seed": seed},
            "control_mode": control_mode,
            "elapsed_steps": steps,
            "info": {"success": bool(arrays["success"][-1])},
            "faea": {
                "source_run": str(trace.run),
                "episode_digest": trace.episode.get("actions_digest"),
                "instruction": trace.head.instruction,
                "settle_steps": len(trace.head.settle),
                "episode_steps": trace.steps,
                "outcome": trace.episode.get("outcome", "success"),  # a failed try's (--include-failures) says so
            },
        }
    )
    # Long enough for every recorded step: a replay must not be cut off by the time limit.
    info["env_info"]["max_episode_steps"] = max(info["env_info"]["max_episode_steps"], steps)
    write_json(json_path, info)
    return f"traj_{episode_id}"


def _info(trace: EpisodeTrace, provenance: dict[str, Any], control_mode: str) -> dict[str, Any]:
    environment = trace.head.environment
    kwargs = {**environment.get("env_kwargs", {}), "control_mode": control_mode}
    if kwargs.get("sim_backend") in (None, "cpu"):
        kwargs["sim_backend"] = "physx_cpu"
    return {
        "env_info": {
            "env_id": environment.get("env_name", trace.episode["task"]),
            "env_kwargs": kwargs,
            "max_episode_steps": int(environment.get("max_episode_steps") or 0),
        },
        "source_type": "faea",
        "source_desc": "successful agent episodes re-run by faea export: settle steps first, then the episode's",
        "faea": {**provenance, "written_at": now()},
        "episodes": [],
    }
