"""The data loop's pipeline, end to end and small: the scripted agent's MetaWorld runs, exported in the
gym layout with a camera (read back with LeRobotDataset beside the env's own observation of each seed),
a LeRobot ACT policy on the state and the image trained for a few steps by `lerobot-train`, run by
`faea eval` (the pipeline, not the success: three training steps learn nothing)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np

from faea.contract.errors import UnavailableError
from faea.export.lerobot_export import lerobot_python
from faea.export.lerobot_gym import ENVIRONMENT, STATE, field_names, policy_inputs, split_fields
from faea.gym import FaeaSimEnv
from tests.conftest import skip_unless_installed
from tests.launcher.test_evaluate import faea, rows_of

try:
    PYTHON = lerobot_python()
except UnavailableError as exc:
    skip_unless_installed(str(exc))

TINY_ACT = [
    "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false", "--policy.dim_model=32",
    "--policy.dim_feedforward=64", "--policy.n_heads=2", "--policy.n_encoder_layers=1",
    "--policy.n_vae_encoder_layers=1", "--policy.chunk_size=5", "--policy.n_action_steps=5",
    "--policy.pretrained_backbone_weights=null",  # offline: the image backbone starts from scratch
]  # fmt: skip
CAMERA, SIZE = "corner", 64


READ_FIRST_FRAMES = """
import json, sys
from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset(sys.argv[1], root=sys.argv[2])
first = [int(ds.meta.episodes[e]["dataset_from_index"]) for e in range(ds.num_episodes)]
keys = ["observation.state", "observation.environment_state", "action", "native_action"]
image = "observation.images.corner"
print(json.dumps({"frames": [{**{k: ds[i][k].tolist() for k in keys}, "image": list(ds[i][image].shape),
                              "image_mean": float(ds[i][image].mean())} for i in first],
                  "video_keys": list(ds.meta.video_keys), "features": ds.meta.info["features"]}))
"""
SEEDS = (0, 1, 2)


def check_dataset(dataset: Path, demos: Path, scratch: Path) -> None:
    """The dataset holds, frame by frame, what the env observes of the same seed and the action it takes."""
    done = subprocess.run(
        [str(PYTHON), "-c", READ_FIRST_FRAMES, "faea/metaworld-reach-v3", str(dataset)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    read = json.loads(done.stdout.strip().splitlines()[-1])
    assert read["video_keys"] == [f"observation.images.{CAMERA}"]
    env = FaeaSimEnv("metaworld", "reach-v3", out=str(scratch), cameras=[CAMERA], image_size=(SIZE, SIZE))
    try:
        robot, environment = split_fields(env.state_fields)
        features = read["features"]
        assert (
            features[STATE]["names"]
            == field_names(robot)
            == ["hand_pos.x", "hand_pos.y", "hand_pos.z", "gripper_opening"]
        )
        assert features[ENVIRONMENT]["names"] == field_names(environment)
        assert features["action"]["names"] == env.action_names == ["x", "y", "z", "gripper"]
        for seed, frame in zip(SEEDS, read["frames"], strict=True):
            observation, _ = env.reset(seed=seed)
            expected = policy_inputs(observation, env.state_fields)  # what `faea eval` feeds a LeRobot policy
            assert np.allclose(frame[STATE], expected[STATE], atol=1e-6)
            assert np.allclose(frame[ENVIRONMENT], expected[ENVIRONMENT], atol=1e-6)
            # The frame is what the env renders (AV1 is lossy: the mean brightness, not every pixel).
            assert frame["image"] == [3, SIZE, SIZE]
            assert abs(frame["image_mean"] - observation["images"][CAMERA].mean() / 255) < 0.03
            episode = json.loads((demos / "metaworld" / "reach-v3" / f"seed-{seed}" / "episode.json").read_text())
            first = episode["actions"][0]
            assert np.allclose(frame["action"], [*first["target"], first["gripper"]], atol=1e-6)
            assert len(frame["native_action"]) == 4  # MetaWorld's own: the hand's delta and the gripper
    finally:
        env.close()


def train(dataset: Path, out: Path) -> None:
    """LeRobot's own training script, as a user runs it (in the LeRobot environment)."""
    command = [str(PYTHON), "-m", "lerobot.scripts.lerobot_train", f"--dataset.repo_id=faea/{dataset.name}",
               f"--dataset.root={dataset.resolve()}", *TINY_ACT, "--steps=3", "--batch_size=4", "--num_workers=0",
               "--eval_freq=0", "--save_freq=3", "--log_freq=1", "--wandb.enable=false", f"--output_dir={out}"]  # fmt: skip
    done = subprocess.run(
        command,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"},
    )
    assert done.returncode == 0, done.stderr[-3000:]


def test_a_lerobot_policy_trained_on_an_exported_dataset_runs_through_faea_eval(tmp_path: Path):
    demos, data, policy = tmp_path / "demos", tmp_path / "data", tmp_path / "policy"
    done = faea("batch", "--benchmark", "metaworld", "--tasks", "reach-v3", "--seeds", *map(str, SEEDS),
                "--agent", "scripted", "--parallel", "2", "--out", demos)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    done = faea("export", demos, "--format", "lerobot", "--layout", "gym", "--cameras", CAMERA,
                "--image-size", str(SIZE), "--out", data)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    dataset = data / "metaworld" / "reach-v3"
    check_dataset(dataset, demos, tmp_path / "gym")
    quality = json.loads((data / "quality.json").read_text())["tasks"]
    assert [(q["task"], q["episodes"], q["duplicate_starts"]) for q in quality] == [("reach-v3", 3, 0)]
    assert quality[0]["start_spread_m"] > 0.01, "MetaWorld's seeds move the goal"
    train(dataset, policy)

    out = tmp_path / "eval"
    done = faea("eval", "--benchmark", "metaworld", "--tasks", "reach-v3", "--seeds", "1000", "--policy", policy,
                "--max-episode-steps", "12", "--no-video", "--out", out)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    (row,) = rows_of(out)
    assert row["status"] in ("solved", "failed"), row["stop_reason"]  # it ran: no error, whatever it achieved
    assert json.loads((out / "batch.json").read_text())["policy_kind"] == "lerobot"
    calls = [json.loads(line) for line in (Path(row["folder"]) / "tool_calls.jsonl").read_text().splitlines()]
    steps = [c for c in calls if c["tool"] == "step"]
    assert calls[0]["tool"] == "reset" and 0 < len(steps) <= 12 and not any(c["error"] for c in calls)
    looks = [c for c in calls if c["tool"] == "get_obs"]  # the env renders the policy's camera at its size
    assert looks and all(c["arguments"] == {"camera": CAMERA, "width": SIZE, "height": SIZE} for c in looks)
    targets = np.array([c["arguments"]["target"] for c in steps])
    assert np.all(np.abs(targets) < 1.5), "the policy's actions, unnormalized, are targets in metres"
    assert len({tuple(t) for t in targets.round(4)}) > 1, "the policy acts on what it observes"

    # The same policy on a benchmark it was not trained for is refused, saying why.
    done = faea("eval", "--benchmark", "fake", "--tasks", "pick-place", "--policy", policy, "--no-video",
                "--max-episode-steps", "12", "--out", tmp_path / "other")  # fmt: skip
    (row,) = rows_of(tmp_path / "other")
    reason = json.loads((Path(row["folder"]) / "meta.json").read_text())["stop_reason"]
    assert row["status"] == "errored" and f"looks through {CAMERA}, and unknown camera(s) {CAMERA}" in reason
    assert "valid cameras: top" in reason, reason
