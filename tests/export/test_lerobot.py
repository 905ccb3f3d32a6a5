"""LeRobotDataset v3 written by lerobot itself, loaded back with LeRobotDataset: counts, features, video, instruction."""

from __future__ import annotations

import json
from pathlib import Path

import anyio
import h5py
import numpy as np
import pytest

from faea.contract.errors import UnavailableError
from faea.export import ExportOptions, export_runs
from faea.export.lerobot_export import inspect, lerobot_python, merge
from tests.conftest import skip_unless_installed
from tests.export.conftest import solve

try:
    lerobot_python()
except UnavailableError as exc:
    skip_unless_installed(str(exc))


@pytest.fixture(scope="module")
def exported(runs: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    folders = [solve(runs, "metaworld", "pick-place-v3"), solve(runs, "libero", "libero_object/0")]
    out = tmp_path_factory.mktemp("datasets")
    record = anyio.run(lambda: export_runs(folders, ExportOptions("lerobot", out / "lerobot", size=(64, 64))))
    hdf5 = anyio.run(lambda: export_runs(folders, ExportOptions("hdf5", out / "hdf5", size=(64, 64))))
    return {"record": record, "hdf5": hdf5, "folders": folders}


def test_lerobot_round_trip(exported: dict):
    """MetaWorld (faea's general layout): loaded back by LeRobotDataset, frames decoded."""
    record = exported["record"]
    assert record["refused"] == [] and record["episodes_exported"] == 2
    (entry,) = [e for e in record["exported"] if e["dataset"].endswith("/metaworld")]
    loaded = anyio.run(lambda: inspect(Path(entry["dataset"])))
    assert loaded["codebase_version"] == "v3.0"
    assert loaded["num_episodes"] == 1 and loaded["num_frames"] == entry["steps"] == loaded["episodes"][0]["frames"]
    features = loaded["features"]
    assert loaded["video_keys"] == ["observation.images.image", "observation.images.image2"]
    assert features["observation.images.image"]["shape"] == [64, 64, 3]
    assert features["action"]["shape"] == [4] and features["abstract_action"]["shape"] == [7]
    assert features["observation.state"]["shape"] == [7] and "observation.environment_state" in features
    assert features["next.reward"]["shape"] == [1] and features["next.success"]["dtype"] == "bool"
    # Frames decode (channel first, as LeRobotDataset returns them) and the instruction survives.
    assert loaded["sample_shapes"]["observation.images.image"] == [3, 64, 64]
    assert loaded["tasks"] == [entry["instruction"]] and loaded["episodes"][0]["task"] == entry["instruction"]
    provenance = json.loads((Path(entry["dataset"]) / "meta" / "faea_provenance.json").read_text())
    assert provenance["benchmark"] == "metaworld" and provenance["faea_version"]
    assert provenance["episodes"][0]["run"] == entry["run"] and provenance["episodes"][0]["episode_digest"]
    assert provenance["cameras"]["observation.images.image"] == "corner"
    # The decoded video shows what the simulator rendered: the same scene as the HDF5 export's raw frames.
    hdf5 = next(Path(p) for p in exported["hdf5"]["datasets"] if "/metaworld/" in p)
    with h5py.File(hdf5, "r") as f:
        raw = np.asarray(f["data/demo_0/obs/corner_image"])
    decoded = loaded["episodes"][0]["images"]["observation.images.image"]
    assert abs(decoded["first_mean"] - raw[0].mean() / 255) < 0.03
    assert abs(decoded["last_mean"] - raw[-1].mean() / 255) < 0.03


def test_libero_is_the_community_layout_and_merges_with_lerobots_own_tool(exported: dict, tmp_path: Path):
    (entry,) = [e for e in exported["record"]["exported"] if e["dataset"].endswith("/libero")]
    root = Path(entry["dataset"])
    loaded = anyio.run(lambda: inspect(root))
    features = loaded["features"]
    assert loaded["fps"] == 10 and loaded["robot_type"] == "panda" and loaded["num_frames"] == entry["steps"]
    assert loaded["image_keys"] == ["observation.images.image", "observation.images.wrist_image"]
    assert features["observation.images.image"] == {"dtype": "image", "shape": [64, 64, 3]}
    assert features["observation.state"]["shape"] == [8] and features["action"]["shape"] == [7]
    assert set(features) == {
        "observation.images.image", "observation.images.wrist_image", "observation.state", "action",
        "timestamp", "frame_index", "episode_index", "index", "task_index",
    }  # fmt: skip
    assert loaded["tasks"] == [entry["instruction"]]
    # A second faea-made dataset of the same layout, then lerobot's own aggregate_datasets over both.
    again = anyio.run(
        lambda: export_runs([exported["folders"][1]], ExportOptions("lerobot", tmp_path / "b", size=(64, 64)))
    )
    merged = tmp_path / "merged"
    anyio.run(lambda: merge(merged, [root, Path(again["exported"][0]["dataset"])]))
    both = anyio.run(lambda: inspect(merged))
    assert both["num_episodes"] == 2 and both["num_frames"] == 2 * entry["steps"]
    assert both["features"] == features and both["fps"] == 10
    # The frames are LIBERO's raw render turned 180 degrees, as the community datasets store them.
    hdf5 = next(Path(p) for p in exported["hdf5"]["datasets"] if "/libero/" in p)
    with h5py.File(hdf5, "r") as f:
        raw = np.asarray(f["data/demo_0/obs/agentview_rgb"])  # LIBERO's own rows (OpenGL's)
    decoded = loaded["episodes"][0]["images"]["observation.images.image"]
    assert abs(decoded["first_mean"] - raw[0].mean() / 255) < 0.03
