"""HDF5 exports in the benchmarks' own layouts, read back by the formats' own loaders.

LIBERO: LIBERO's official layout, read by robomimic's ``SequenceDataset`` with the arguments LIBERO's
own loader (``libero/lifelong/datasets.py``) passes it, and its ``actions`` replayed in LIBERO's own env
from ``states[0]``. robosuite and MetaWorld: robomimic's layout, read by ``SequenceDataset``. Every file:
the native actions replayed from states[0] in faea's simulator, bit for bit.
"""

from __future__ import annotations

import json
from pathlib import Path

import anyio
import h5py
import numpy as np
import pytest

from faea.export import ExportOptions, export_runs
from faea.export.verify import replay_demo
from tests.conftest import import_or_skip
from tests.export.conftest import solve

CASES = [("metaworld", "pick-place-v3"), ("libero", "libero_object/0"), ("robosuite", "Lift")]


class Exports:
    """Each task's HDF5 export, made the first time a test asks for it (the tests only read it)."""

    def __init__(self, runs: Path, out: Path) -> None:
        self.runs, self.out = runs, out
        self._made: dict[tuple[str, str], tuple[Path, Path, int]] = {}

    def of(self, benchmark: str, task: str) -> tuple[Path, Path, int]:
        """The run folder of `task`, its HDF5 file, and its steps."""
        if (benchmark, task) not in self._made:
            folder = solve(self.runs, benchmark, task)
            options = ExportOptions("hdf5", self.out / benchmark, size=(64, 64))
            record = anyio.run(lambda: export_runs([folder], options))
            assert record["refused"] == [] and record["episodes_exported"] == 1
            (path,) = (Path(p) for p in record["datasets"])
            self._made[benchmark, task] = (folder, path, record["exported"][0]["steps"])
        return self._made[benchmark, task]


@pytest.fixture(scope="module")
def exports(runs: Path, tmp_path_factory: pytest.TempPathFactory) -> Exports:
    return Exports(runs, tmp_path_factory.mktemp("hdf5"))


def _sequence_dataset(path: Path, rgb: list[str], low_dim: list[str]):
    """robomimic's own loader, as LIBERO's `get_dataset` (and robomimic's training) builds it."""
    import_or_skip("robomimic", "robomimic (make install adds robomimic 0.3.0) is not installed")
    import robomimic.utils.obs_utils as obs_utils
    from robomimic.utils.dataset import SequenceDataset

    obs_utils.initialize_obs_utils_with_obs_specs({"obs": {"rgb": rgb, "low_dim": low_dim}})
    return SequenceDataset(
        hdf5_path=str(path),
        obs_keys=[*rgb, *low_dim],
        dataset_keys=["actions"],
        load_next_obs=False,
        frame_stack=1,
        seq_length=10,
        pad_frame_stack=True,
        pad_seq_length=True,
        get_pad_mask=False,
        goal_mode=None,
        hdf5_cache_mode="low_dim",
        hdf5_use_swmr=False,
        hdf5_normalize_obs=None,
        filter_by_attribute=None,
    )


@pytest.mark.parametrize(("benchmark", "task"), CASES)
def test_hdf5_export_replays_from_its_first_state(exports: Exports, benchmark: str, task: str):
    folder, path, steps = exports.of(benchmark, task)
    with h5py.File(path, "r") as f:
        data = f["data"]
        env_args = json.loads(data.attrs["env_args"])
        assert {"env_name", "type", "env_kwargs"} <= set(env_args) and data.attrs["total"] == steps
        assert data.attrs["num_demos"] == 1
        faea = json.loads(data.attrs["faea"])
        assert faea["benchmark"] == benchmark and faea["task"] == task and faea["faea_version"]
        demo = data["demo_0"]
        assert demo.attrs["num_samples"] == steps and demo.attrs["source_run"] == str(folder)
        assert demo.attrs["episode_digest"] == json.loads((folder / "meta.json").read_text())["episode_digest"]
        assert demo["actions"].shape == (steps, 4 if benchmark == "metaworld" else 7)
        assert demo["states"].shape[0] == steps and demo["rewards"].shape == (steps,) and demo["dones"][-1] == 1
        if benchmark != "metaworld":
            assert "<mujoco" in demo.attrs["model_file"]
    replayed = anyio.run(lambda: replay_demo(path, "demo_0"))
    assert replayed["success"] and replayed["success_step"] == replayed["recorded_success_step"] == steps
    assert replayed["max_state_error"] == 0.0, "the replay reproduces every recorded state exactly"


def test_libero_export_is_libero_layout_read_by_its_loader_and_replayed_by_its_env(exports: Exports):
    _, path, steps = exports.of("libero", "libero_object/0")
    with h5py.File(path, "r") as f:
        data, demo = f["data"], f["data/demo_0"]
        assert data.attrs["macros_image_convention"] == "opengl" and data.attrs["env_name"]
        assert json.loads(data.attrs["problem_info"])["language_instruction"].startswith("pick ")
        assert "(:language" in data.attrs["bddl_file_content"] and json.loads(data.attrs["env_args"])["type"] == 1
        assert set(demo["obs"]) == {
            "agentview_rgb", "eye_in_hand_rgb", "ee_states", "ee_pos", "ee_ori", "gripper_states", "joint_states"
        }  # fmt: skip
        assert demo["obs/agentview_rgb"].shape == (steps, 64, 64, 3) and demo["obs/agentview_rgb"].dtype == np.uint8
        assert demo["obs/ee_states"].shape == (steps, 6) and demo["obs/gripper_states"].shape == (steps, 2)
        assert demo["obs/joint_states"].shape == (steps, 7) and demo["robot_states"].shape == (steps, 9)
        assert demo["rewards"].dtype == np.uint8 and list(demo["rewards"][-2:]) == [0, 1]
        states, actions = np.asarray(demo["states"]), np.asarray(demo["actions"])
        assert np.array_equal(demo.attrs["init_state"], states[0])
        bddl = data.attrs["bddl_file_name"]
    dataset = _sequence_dataset(path, ["agentview_rgb", "eye_in_hand_rgb"], ["gripper_states", "joint_states"])
    sample = dataset[0]
    assert len(dataset) == steps and sample["actions"].shape == (10, 7)
    assert sample["obs"]["agentview_rgb"].shape == (10, 64, 64, 3)

    # LIBERO's own env, from states[0], with the recorded actions.
    from libero.libero import get_libero_path
    from libero.libero.envs import OffScreenRenderEnv

    np.random.seed(0)  # LIBERO places its fixtures from NumPy's global generator as it builds
    env = OffScreenRenderEnv(
        bddl_file_name=str(Path(get_libero_path("bddl_files")) / bddl), camera_heights=64, camera_widths=64
    )
    try:
        env.reset()
        env.set_init_state(states[0])
        done_at = None
        for step, action in enumerate(actions, 1):
            env.step(action)
            if done_at is None and env.check_success():
                done_at = step
    finally:
        env.close()
    assert done_at == steps, "LIBERO's own env reaches success where the episode did"


def test_robosuite_export_is_read_by_robomimic(exports: Exports):
    _, path, steps = exports.of("robosuite", "Lift")
    with h5py.File(path, "r") as f:
        obs = f["data/demo_0/obs"]
        assert f["data"].attrs["macros_image_convention"] == "opengl"
        assert {"robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "robot0_joint_pos"} <= set(obs)
        assert "agentview_image" in obs and "robot0_eye_in_hand_image" in obs
    dataset = _sequence_dataset(
        path, ["agentview_image", "robot0_eye_in_hand_image"], ["robot0_eef_pos", "robot0_eef_quat", "object"]
    )
    sample = dataset[0]
    assert len(dataset) == steps and sample["obs"]["robot0_eef_pos"].shape == (10, 3)
    assert sample["obs"]["agentview_image"].dtype == np.uint8
