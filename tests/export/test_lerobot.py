"""LeRobotDataset v3 written by lerobot itself, loaded back with LeRobotDataset: counts, features, video, instruction."""

from __future__ import annotations

import json
from pathlib import Path

import anyio
import h5py
import numpy as np
import pytest

from faea.adapters.errors import UnavailableError
from faea.export import ExportOptions, export_runs
from faea.export.lerobot_export import inspect, lerobot_python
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


@pytest.mark.parametrize(("benchmark", "action_size"), [("metaworld", 4), ("libero", 7)])
def test_lerobot_round_trip(exported: dict, benchmark: str, action_size: int):
    record = exported["record"]
    assert record["refused"] == [] and record["episodes_exported"] == 2
    (entry,) = [e for e in record["exported"] if e["dataset"].endswith(f"/{benchmark}")]
    loaded = anyio.run(lambda: inspect(Path(entry["dataset"])))
    assert loaded["codebase_version"] == "v3.0"
    assert loaded["num_episodes"] == 1 and loaded["num_frames"] == entry["steps"] == loaded["episodes"][0]["frames"]
    features = loaded["features"]
    assert loaded["video_keys"] == ["observation.images.image", "observation.images.image2"]
    assert features["observation.images.image"]["shape"] == [64, 64, 3]
    assert features["action"]["shape"] == [action_size] and features["abstract_action"]["shape"] == [7]
    assert features["observation.state"]["shape"] == [7] and "observation.environment_state" in features
    assert features["next.reward"]["shape"] == [1] and features["next.success"]["dtype"] == "bool"
    # Frames decode (channel first, as LeRobotDataset returns them) and the instruction survives.
    assert loaded["sample_shapes"]["observation.images.image"] == [3, 64, 64]
    assert loaded["tasks"] == [entry["instruction"]] and loaded["episodes"][0]["task"] == entry["instruction"]
    provenance = json.loads((Path(entry["dataset"]) / "meta" / "faea_provenance.json").read_text())
    assert provenance["benchmark"] == benchmark and provenance["faea_version"]
    assert provenance["episodes"][0]["run"] == entry["run"] and provenance["episodes"][0]["episode_digest"]
    camera = provenance["cameras"]["observation.images.image"]
    assert camera in ("corner", "agentview")
    # The decoded video shows what the simulator rendered: the same scene as the HDF5 export's raw frames.
    hdf5 = next(Path(p) for p in exported["hdf5"]["datasets"] if f"/{benchmark}/" in p)
    with h5py.File(hdf5, "r") as f:
        raw = np.asarray(f[f"data/demo_0/obs/{camera}_image"])
    decoded = loaded["episodes"][0]["images"]["observation.images.image"]
    assert abs(decoded["first_mean"] - raw[0].mean() / 255) < 0.03
    assert abs(decoded["last_mean"] - raw[-1].mean() / 255) < 0.03
