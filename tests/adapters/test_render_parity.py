"""faea's images are the benchmark's own: the same state drawn by faea (``quality="benchmark"``) and by the
benchmark's own renderer agree within a tight bound (PSNR >= 35 dB) at two cameras of each simulator.

The benchmark's side is built the way its datasets are made: robosuite and LIBERO envs with their camera
observations on (robosuite's ``MjRenderContextOffscreen``: collision meshes hidden, OpenGL's bottom-up
rows), MetaWorld's gymnasium ``MujocoRenderer``, ManiSkill's sensor observations. The interactive quality
draws the same geometry (no collision meshes), only without shadows and antialiasing.
"""

from __future__ import annotations

import os

import numpy as np

from faea.adapters.registry import get_benchmark
from tests.conftest import import_or_skip, require_maniskill

PSNR_DB = 35.0
SIZE = 128


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    error = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if error == 0 else 10 * np.log10(255.0**2 / error)


def collision_green(image: np.ndarray) -> int:
    """Pixels of robosuite's collision-mesh green (rgba about (0, 0.5, 0))."""
    return int(((image[..., 1] > 90) & (image[..., 0] < 50) & (image[..., 2] < 50)).sum())


def _robosuite_camera_env(task: str, cameras: tuple[str, ...]):
    """robosuite's own env for `task`, built as faea's adapter builds it but with camera observations."""
    import robosuite

    np.random.seed(0)  # the adapter's seed: the same object sizes
    return robosuite.make(
        task,
        robots="Panda",
        controller_configs=robosuite.load_controller_config(default_controller="OSC_POSE"),
        has_renderer=False,
        has_offscreen_renderer=True,
        use_camera_obs=True,
        camera_names=list(cameras),
        camera_heights=SIZE,
        camera_widths=SIZE,
        hard_reset=False,
        ignore_done=True,
        horizon=10**6,
    )


def _compare(adapter, own: dict[str, np.ndarray]) -> None:
    for camera, theirs in own.items():
        ours = adapter.render(camera, SIZE, SIZE, "benchmark")
        assert ours.shape == theirs.shape == (SIZE, SIZE, 3)
        assert psnr(ours, theirs) >= PSNR_DB, f"{camera}: {psnr(ours, theirs):.1f} dB"
        fast = adapter.render(camera, SIZE, SIZE, "interactive")
        assert collision_green(fast) == collision_green(ours) == collision_green(theirs) == 0, camera


def test_robosuite_frames_match_robosuite_own_camera_observations():
    import_or_skip("robosuite", "robosuite (faea[libero]) is not installed")
    adapter = get_benchmark("robosuite").make("Lift")
    cameras = ("frontview", "agentview")
    env = _robosuite_camera_env("Lift", cameras)
    try:
        adapter.reset(3)
        env.reset()
        env.sim.set_state_from_flattened(adapter.sim_state())
        env.sim.forward()
        obs = env._get_observations(force_update=True)
        # robosuite's image convention is OpenGL's (macros.IMAGE_CONVENTION "opengl"): bottom row first.
        _compare(adapter, {c: np.flipud(obs[f"{c}_image"]) for c in cameras})
    finally:
        env.close()
        adapter.close()


def test_libero_frames_match_libero_own_camera_observations():
    import_or_skip("libero", "LIBERO (faea[libero]) is not installed")
    from libero.libero.envs import OffScreenRenderEnv

    adapter = get_benchmark("libero").make("libero_object/0")
    np.random.seed(0)  # the adapter's seed: LIBERO places its fixtures from NumPy's global generator
    env = OffScreenRenderEnv(bddl_file_name=adapter._files.bddl, camera_heights=SIZE, camera_widths=SIZE)
    try:
        env.reset()
        adapter.reset(2)
        obs = env.set_init_state(adapter.sim_state())
        own = {"agentview": obs["agentview_image"], "robot0_eye_in_hand": obs["robot0_eye_in_hand_image"]}
        _compare(adapter, {c: np.flipud(image) for c, image in own.items()})  # LIBERO's datasets: OpenGL rows
    finally:
        env.close()
        adapter.close()


def test_metaworld_frames_match_gymnasiums_renderer():
    import_or_skip("metaworld", "MetaWorld (faea[metaworld]) is not installed")
    from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

    adapter = get_benchmark("metaworld").make("pick-place-v3")
    try:
        adapter.reset(5)
        env = adapter._env
        # faea's frames first: a gymnasium renderer made and freed between two of faea's multisampled
        # frames in one process spoils the second (two GL stacks in one process; faea runs only its own).
        ours = {camera: adapter.render(camera, SIZE, SIZE, "benchmark") for camera in ("corner", "topview")}
        for camera, frame in ours.items():
            renderer = MujocoRenderer(env.model, env.data, width=SIZE, height=SIZE, camera_name=camera)
            theirs = renderer.render("rgb_array")
            renderer.close()
            # faea shows MetaWorld's corner cameras upright (they are mounted upside down).
            theirs = theirs[::-1, ::-1] if camera.startswith("corner") else theirs
            assert psnr(frame, theirs) >= PSNR_DB, camera
    finally:
        adapter.close()


def test_maniskill_frames_are_its_own_sensor_images():
    require_maniskill()
    import gymnasium

    adapter = get_benchmark("maniskill").make("PlugCharger-v1")
    try:
        adapter.reset(4)
        env = gymnasium.make(
            "PlugCharger-v1",
            num_envs=1,
            obs_mode="rgb",
            control_mode="pd_ee_pose",
            sim_backend="cpu",
            render_backend="cpu",
        )
        obs, _ = env.reset(seed=4, options={"reconfigure": True})
        for camera in ("base_camera", "hand_camera"):
            theirs = np.asarray(obs["sensor_data"][camera]["rgb"].cpu().numpy())[0]
            height, width = theirs.shape[:2]
            assert psnr(adapter.render(camera, width, height, "benchmark"), theirs) >= PSNR_DB, camera
        env.close()
    finally:
        adapter.close()


os.environ.setdefault("MUJOCO_GL", "egl")
