"""robomimic/LIBERO-style HDF5: the layout, and the native actions replayed from states[0] in a fresh simulator."""

from __future__ import annotations

import json
from pathlib import Path

import anyio
import h5py
import pytest

from faea.export import ExportOptions, export_runs
from faea.export.verify import replay_demo
from tests.export.conftest import solve

CASES = [("metaworld", "pick-place-v3"), ("libero", "libero_object/0"), ("robosuite", "Lift")]


@pytest.mark.parametrize(("benchmark", "task"), CASES)
def test_hdf5_export_replays_from_its_first_state(runs: Path, tmp_path: Path, benchmark: str, task: str):
    folder = solve(runs, benchmark, task)
    options = ExportOptions("hdf5", tmp_path / "data", size=(64, 64))
    record = anyio.run(lambda: export_runs([folder], options))
    assert record["refused"] == [] and record["episodes_exported"] == 1
    (path,) = (Path(p) for p in record["datasets"])
    steps = record["exported"][0]["steps"]
    with h5py.File(path, "r") as f:
        data = f["data"]
        env_args = json.loads(data.attrs["env_args"])
        assert set(env_args) == {"env_name", "type", "env_kwargs"} and data.attrs["total"] == steps
        faea = json.loads(data.attrs["faea"])
        assert faea["benchmark"] == benchmark and faea["task"] == task and faea["faea_version"]
        demo = data["demo_0"]
        assert demo.attrs["num_samples"] == steps and demo.attrs["source_run"] == str(folder)
        assert demo.attrs["episode_digest"] == json.loads((folder / "meta.json").read_text())["episode_digest"]
        assert demo["actions"].shape == (steps, 4 if benchmark == "metaworld" else 7)
        assert demo["states"].shape[0] == steps and demo["rewards"].shape == (steps,) and demo["dones"][-1] == 1
        assert demo["success"][-1] == 1 and not demo["success"][:-1].any(), "an episode ends where success first holds"
        images = [k for k in demo["obs"] if k.endswith("_image")]
        assert len(images) == 2 and demo["obs"][images[0]].shape == (steps, 64, 64, 3)
        assert demo["obs/robot0_eef_pos"].shape == (steps, 3) and demo["obs/robot0_eef_quat"].shape == (steps, 4)
        assert demo["obs/object"].shape[0] == steps and json.loads(demo["obs/object"].attrs["names"])
        if benchmark != "metaworld":
            assert "<mujoco" in demo.attrs["model_file"]
        if benchmark == "libero":
            assert "(:language" in data.attrs["bddl_file_content"]
            assert json.loads(data.attrs["problem_info"])["language_instruction"].startswith("pick ")
    replayed = anyio.run(lambda: replay_demo(path, "demo_0"))
    assert replayed["success"] and replayed["success_step"] == replayed["recorded_success_step"] == steps
    assert replayed["max_state_error"] == 0.0, "the replay reproduces every recorded state exactly"
