"""Write (and read back) a LeRobotDataset v3 with the lerobot library itself.

This file runs in the LeRobot environment (`.venv-lerobot`: lerobot 0.4.4 with the torch it
supports; see docs/data.md), not in faea's, and imports nothing of faea. `faea export` starts it:

    python lerobot_writer.py write SPEC.json     # then one staged episode (.npz) path per stdin line
    python lerobot_writer.py inspect ROOT        # load with LeRobotDataset, print a JSON summary
    python lerobot_writer.py merge OUT ROOT...   # lerobot's own aggregate_datasets, into OUT

``write`` creates the dataset from the spec (``repo_id``, ``root``, ``fps``, ``robot_type``,
``features``), and for each staged episode adds its frames (``add_frame``), saves it
(``save_episode``) and answers ``saved <index> <frames>`` on stdout; at the end of stdin it calls
``finalize`` (without which the parquet footers are missing) and prints ``done``.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

# Nothing is fetched from a hub: the dataset is local, and this machine may have no network.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import numpy as np

# This process's stdout is the channel to faea; what the libraries print (SVT-AV1 and PyAV write
# to file descriptor 1 from C) goes to stderr instead.
_CHANNEL = os.fdopen(os.dup(1), "w", buffering=1)
os.dup2(2, 1)
sys.stdout = sys.stderr


def say(line: str) -> None:
    _CHANNEL.write(line + "\n")
    _CHANNEL.flush()


def _features(spec: dict[str, Any]) -> dict[str, Any]:
    return {name: {**feature, "shape": tuple(feature["shape"])} for name, feature in spec["features"].items()}


def write(spec_path: Path) -> int:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    spec = json.loads(Path(spec_path).read_text())
    features = _features(spec)
    dataset = LeRobotDataset.create(
        spec["repo_id"],
        fps=int(spec["fps"]),
        features=features,
        root=spec["root"],
        robot_type=spec.get("robot_type"),
        use_videos=any(feature["dtype"] == "video" for feature in features.values()),
        vcodec=spec.get("vcodec", "libsvtav1"),
    )
    try:
        for index, line in enumerate(sys.stdin):
            staged = np.load(line.strip())
            task = str(staged["task"])
            frames = int(staged["frames"])
            for t in range(frames):
                frame = {name: staged[name][t] for name in features}
                frame["task"] = task
                dataset.add_frame(frame)
            dataset.save_episode()
            say(f"saved {index} {frames}")
    finally:
        dataset.finalize()
    say("done")
    return 0


def inspect(root: Path) -> int:
    """Load the dataset as a training pipeline would and summarize it, decoding video frames."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    meta_info = json.loads((Path(root) / "meta" / "info.json").read_text())
    dataset = LeRobotDataset(meta_info.get("repo_id", "faea/export"), root=root)
    episodes = []
    for episode in range(dataset.num_episodes):
        start = int(dataset.meta.episodes[episode]["dataset_from_index"])
        end = int(dataset.meta.episodes[episode]["dataset_to_index"])
        first, last = dataset[start], dataset[end - 1]
        images = {
            key: {
                "shape": list(first[key].shape),
                "first_mean": float(first[key].float().mean()),
                "last_mean": float(last[key].float().mean()),
            }
            for key in dataset.meta.camera_keys
        }
        episodes.append({"index": episode, "frames": end - start, "task": first["task"], "images": images})
    sample = dataset[0]
    summary = {
        "codebase_version": meta_info.get("codebase_version"),
        "num_episodes": dataset.num_episodes,
        "num_frames": dataset.num_frames,
        "fps": dataset.fps,
        "features": {k: {"dtype": v["dtype"], "shape": list(v["shape"])} for k, v in dataset.features.items()},
        "sample_shapes": {k: list(v.shape) for k, v in sample.items() if isinstance(v, torch.Tensor)},
        "video_keys": list(dataset.meta.video_keys),
        "image_keys": list(dataset.meta.image_keys),
        "robot_type": meta_info.get("robot_type"),
        "tasks": sorted(dataset.meta.tasks.index.tolist()),
        "episodes": episodes,
    }
    say(json.dumps(summary))
    return 0


def merge(out: Path, roots: list[Path]) -> int:
    """Merge datasets with lerobot's own tool (it refuses datasets whose features, fps or robot differ)."""
    from lerobot.datasets.aggregate import aggregate_datasets

    repo_ids = [
        json.loads((root / "meta" / "info.json").read_text()).get("repo_id", f"faea/{i}")
        for i, root in enumerate(roots)
    ]
    aggregate_datasets(
        repo_ids=[f"{r}-{i}" for i, r in enumerate(repo_ids)], aggr_repo_id="faea/merged", roots=roots, aggr_root=out
    )
    say("merged")
    return 0


def main(argv: list[str]) -> int:
    if len(argv) < 3 or argv[1] not in ("write", "inspect", "merge") or (argv[1] != "merge" and len(argv) != 3):
        print(__doc__, file=sys.stderr)
        return 2
    if argv[1] == "merge":
        return merge(Path(argv[2]), [Path(a) for a in argv[3:]])
    return write(Path(argv[2])) if argv[1] == "write" else inspect(Path(argv[2]))


if __name__ == "__main__":
    sys.exit(main(sys.argv))
